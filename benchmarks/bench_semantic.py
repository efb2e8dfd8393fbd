"""Semantic stage timings: hash-grid kernels vs the torch twin, distillation targets kernel vs the
torch twin, field training step, evaluation of 1M points, and encoder throughput.

    python -m benchmarks.bench_semantic --device cuda:0 --record      # GPU sizes
    python -m benchmarks.bench_semantic --device cpu --small --threads 1 --record  # CPU sizes
    python -m benchmarks.bench_semantic --device cuda:0 --only targets --record   # one section

Distillation targets (vista_kernels/semantic_targets.py vs distillation_targets_torch): one
frame, 512-d features on the 60 x 80 grid of a 640 x 480 image (patch 8; --small: 15 x 20 of
120 x 160), random depths of which about a fifth are holes or leave the field's box; R samples
= one trainer step's rays of a frame (4096) and every pixel. Both allocate their outputs. On a
GPU the kernel also runs with 4 and 16 channels per thread (CHANNELS_PER_THREAD["cuda"]); then
FieldTrainer.sample (4 frames x 4096 rays, random pixels and the output buffers included; all
samples valid) with both backends.

Field: the default configs/semantic/default.yaml field (L=16, F=2, T=2^19, N 16..1024, MLP 64x2)
with l = 384 (MiniLM). A training step = sample + lift + bilinear lookup of `rays` pixels over
the frames, forward, backward, Adam (FieldTrainer.step, encoder features cached). Encoders:
label-text (MiniLM label embeddings cached, so this is the dense pooling path) and CLIP with the
ViT-B/16 architecture at random weights (weights cannot be downloaded here; the architecture
fixes the cost), dense MaskCLIP path, input short side 224.
"""

from __future__ import annotations

import os

import torch

from benchmarks.common import parser, report, table, time_median
from vista import device as vista_device
from vista.data.frame import PosedFrame
from vista.semantic.encoders import LabelTextEncoder, set_offline_environment
from vista.semantic import field as field_module
from vista.semantic.field import (
    FieldConfig,
    TrainerConfig,
    distillation_targets,
    distillation_targets_torch,
    make_field_trainer,
)
from vista.semantic.hashgrid import HashGridLayout, encode_hashgrid, encode_hashgrid_torch


def _plane_frames(count: int, height: int, width: int, labels: int, seed: int) -> list[PosedFrame]:
    """Frames facing a wall at 2 m with random block labels (geometry only matters for timing)."""
    generator = torch.Generator().manual_seed(seed)
    K = torch.tensor([[0.8 * width, 0.0, width / 2], [0.0, 0.8 * width, height / 2], [0.0, 0.0, 1.0]])
    frames = []
    for index in range(count):
        c2w = torch.eye(4)
        c2w[0, 3] = 0.1 * index
        blocks = torch.randint(0, labels, (height // 8 + 1, width // 8 + 1), generator=generator, dtype=torch.int32)
        label_image = blocks.repeat_interleave(8, 0).repeat_interleave(8, 1)[:height, :width].contiguous()
        frames.append(PosedFrame(rgb=torch.rand(height, width, 3, generator=generator), K=K, c2w=c2w,
                                 depth=torch.full((height, width), 2.0), labels=label_image, name=f"b{index}"))
    return frames


def bench_hashgrid(device: str, small: bool, repeats: int, warmup: int) -> list[list]:
    layout = HashGridLayout.create(16, 2, 19, 16, 1024)
    rows = []
    sizes = [1 << 14] if small else [1 << 16, 1 << 20]
    table_data = (torch.rand(layout.rows, 2, device=device) - 0.5) * 1e-2
    for count in sizes:
        points = torch.rand(count, 3, device=device)
        cotangent = torch.randn(count, layout.output_dim, device=device)
        for name, fn in (("warp", encode_hashgrid), ("torch twin", encode_hashgrid_torch)):
            if name == "torch twin" and count > (1 << 16):
                continue  # the twin materialises [N, 8, F] per level: slow and memory-hungry
            param = table_data.clone().requires_grad_(True)

            def forward(fn=fn, points=points):
                with torch.no_grad():
                    fn(points, param, layout)

            def forward_backward(fn=fn, points=points, param=param):
                (fn(points, param, layout) * cotangent).sum().backward()
                param.grad = None

            rows.append([f"hash grid {name} forward", count, time_median(forward, device, repeats, warmup) * 1e3])
            seconds = time_median(forward_backward, device, repeats, warmup)
            rows.append([f"hash grid {name} fwd+bwd", count, seconds * 1e3])
    return rows


def bench_targets(device: str, small: bool, repeats: int, warmup: int) -> list[list]:
    height, width, cells_h, cells_w = (120, 160, 15, 20) if small else (480, 640, 60, 80)
    channels = 512
    generator = torch.Generator().manual_seed(0)
    K = torch.tensor([[0.8 * width, 0.0, width / 2], [0.0, 0.8 * width, height / 2], [0.0, 0.0, 1.0]])
    c2w = torch.eye(4)
    depth = 0.5 + 3.0 * torch.rand(height, width, generator=generator)
    depth[torch.rand(height, width, generator=generator) < 0.1] = 0.0
    depth = depth.to(device)
    features = torch.nn.functional.normalize(torch.randn(cells_h, cells_w, channels, generator=generator), dim=-1)
    features = features.to(device)
    lower = torch.tensor([-2.0, -2.0, 0.0], device=device)
    upper = torch.tensor([2.0, 2.0, 3.2], device=device)
    K_device, c2w_device = K.to(device), c2w.to(device)
    image = f"{height}x{width}"
    rows = []
    for count in (4096, height * width):
        pixels = torch.randint(0, height * width, (count,), generator=generator, dtype=torch.int32).to(device)
        valid = float(distillation_targets(depth, pixels, features, K, c2w, lower, upper)[2].mean())

        def kernel(pixels=pixels):
            distillation_targets(depth, pixels, features, K, c2w, lower, upper)

        def twin(pixels=pixels):
            distillation_targets_torch(depth, pixels, features, K_device, c2w_device, lower, upper)

        kernel_ms = time_median(kernel, device, repeats, warmup) * 1e3
        twin_ms = time_median(twin, device, repeats, warmup) * 1e3
        rows.append(["warp kernel", image, count, f"{valid:.2f}", kernel_ms, twin_ms / kernel_ms])
        if device.startswith("cuda"):
            default = field_module.CHANNELS_PER_THREAD["cuda"]
            for per_thread in (4, 16):
                field_module.CHANNELS_PER_THREAD["cuda"] = per_thread
                try:
                    ms = time_median(kernel, device, repeats, warmup) * 1e3
                finally:
                    field_module.CHANNELS_PER_THREAD["cuda"] = default
                rows.append([f"warp kernel, {per_thread} channels/thread", image, count, f"{valid:.2f}", ms,
                             twin_ms / ms])
        rows.append(["torch twin (grid_sample)", image, count, f"{valid:.2f}", twin_ms, 1.0])
    frames = _plane_frames(4, height, width, 15, 2)

    class PrecomputedFeatures:  # the encoder's output is cached by the trainer after one call
        dim = channels

        def encode(self, rgb, frame=None):
            return features[None]

    for backend in ("warp", "torch"):
        trainer = make_field_trainer(
            [-5, -5, -1], [5, 5, 4], PrecomputedFeatures(), FieldConfig(backend=backend),
            TrainerConfig(rays_per_frame=4096), device=device,
        )
        valid = float(trainer.sample(frames, None)[2].mean())
        ms = time_median(lambda trainer=trainer: trainer.sample(frames, None), device, repeats, warmup) * 1e3
        rows.append([f"FieldTrainer.sample, backend {backend}, 4 frames", image, 4 * 4096, f"{valid:.2f}", ms, "-"])
    return rows


def bench_field(device: str, small: bool, repeats: int, warmup: int) -> list[list]:
    from vista.semantic.encoders import TextEncoder

    class RandomText(TextEncoder):
        name = "random"

        def __init__(self):
            self.dim, self.device = 384, device

        def _encode(self, texts):
            return torch.randn(len(texts), 384, generator=torch.Generator().manual_seed(len(texts))).to(device)

    height, width = (60, 80) if small else (480, 640)
    frames = _plane_frames(4, height, width, 15, 0)
    labels = {i: f"class {i}" for i in range(15)}
    encoder = LabelTextEncoder(labels, text_encoder=RandomText(), patch_size=8, device=device)
    rows = []
    ray_counts = [1024] if small else [4096, 65536]
    for rays in ray_counts:
        config = TrainerConfig(rays_per_frame=rays // len(frames))
        trainer = make_field_trainer([-5, -5, -1], [5, 5, 4], encoder, FieldConfig(), config, device=device)
        step = time_median(lambda trainer=trainer: trainer.step(frames, None), device, repeats, warmup)
        rows.append(["field training step (sample+fwd+bwd+Adam)", rays, step * 1e3])
    count = 1 << 20  # the 1M points on both devices; fewer repeats on the CPU
    extent = torch.tensor([10.0, 10.0, 5.0], device=device)
    points = torch.rand(count, 3, device=device) * extent - torch.tensor([5.0, 5.0, 1.0], device=device)
    seconds = time_median(lambda: trainer.embed(points), device, min(repeats, 3) if small else repeats, min(warmup, 1))
    rows.append(["field evaluation (embed)", count, seconds * 1e3])
    return rows


def bench_encoders(device: str, small: bool, repeats: int, warmup: int) -> list[list]:
    from vista.semantic.encoders import text_encoder

    height, width = (120, 160) if small else (480, 640)
    batch = 4 if small else 16
    frames = _plane_frames(batch, height, width, 15, 1)
    rgb = torch.stack([frame.rgb for frame in frames]).to(device)
    text = text_encoder("minilm", device=device)
    label_text = LabelTextEncoder(None, text_encoder=text, patch_size=8, device=device)
    label_text.label_embeddings()
    rows = []
    seconds = time_median(lambda: label_text.encode(rgb, frame=frames), device, repeats, warmup)
    rows.append([f"label-text encoder {height}x{width}, batch {batch}", batch, seconds * 1e3, batch / seconds])
    queries = ["a place to sit"] * 64
    seconds = time_median(lambda: text.encode(queries), device, repeats, warmup)
    rows.append(["minilm text encoder, 64 queries", 64, seconds * 1e3, 64 / seconds])

    set_offline_environment()  # before transformers is imported (no hub look-ups, no hub kernels)
    import tempfile

    from transformers import CLIPConfig, CLIPModel

    from vista.semantic.encoders import CLIPImageEncoder

    # The text tower does not enter image timings: one small layer keeps the checkpoint small.
    tiny_text = dict(hidden_size=64, intermediate_size=128, num_hidden_layers=1, num_attention_heads=2)
    if small:  # a narrow ViT on the CPU; the GPU run uses ViT-B/16
        vision = dict(hidden_size=192, intermediate_size=768, num_hidden_layers=4, num_attention_heads=3, patch_size=16)
        config = CLIPConfig(vision_config=vision, text_config=tiny_text, projection_dim=128)
        label = "ViT-tiny/16"
    else:
        config = CLIPConfig(vision_config=dict(patch_size=16), projection_dim=512, text_config=tiny_text)
        label = "ViT-B/16"
    torch.manual_seed(0)
    with tempfile.TemporaryDirectory() as folder:
        CLIPModel(config).save_pretrained(folder)
        clip = CLIPImageEncoder(folder, short_side=224, batch_size=batch, device=device)
        seconds = time_median(lambda: clip.encode(rgb), device, repeats, warmup)
    grid = clip.grid_size(height, width)
    name = f"clip {label} dense {grid[0]}x{grid[1]} from {height}x{width}, batch {batch}"
    rows.append([name, batch, seconds * 1e3, batch / seconds])
    return rows


def main() -> None:
    options = parser(__doc__.splitlines()[0])
    options.add_argument("--threads", type=int, default=None, help="torch CPU threads (default: torch's choice)")
    sections = ("hashgrid", "targets", "field", "encoders")
    options.add_argument("--only", choices=sections, action="append", help="run only these sections (repeatable)")
    args = options.parse_args()
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    device = vista_device.resolve(args.device)
    threads = f"torch CPU threads: {torch.get_num_threads()}."
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    repeats, warmup = args.repeats, args.warmup
    run = set(args.only or sections)
    if "hashgrid" in run:
        kernel_rows = bench_hashgrid(device, args.small, repeats, warmup)
        report("semantic: hash-grid encoding (L=16, F=2, T=2^19)", device,
               table(["operation", "points", "ms"], kernel_rows), args.record, notes=threads)
    if "targets" in run:
        target_rows = bench_targets(device, args.small, repeats, warmup)
        report("semantic: distillation targets (lift, bounds, bilinear lookup; l=512)", device,
               table(["operation", "image", "samples", "valid", "ms", "twin / this"], target_rows), args.record,
               notes=f"Features on the {'15x20' if args.small else '60x80'} grid; Warp CPU kernels run on one "
                     f"thread. {threads}")
    if "field" in run:
        field_rows = bench_field(device, args.small, repeats, warmup)
        report("semantic: field training and evaluation (l=384)", device,
               table(["operation", "points", "ms"], field_rows), args.record, notes=threads)
    if "encoders" in run:
        encoder_rows = bench_encoders(device, args.small, repeats, warmup)
        report("semantic: encoder throughput", device,
               table(["encoder", "batch", "ms", "frames/s"], encoder_rows), args.record,
               notes=f"CLIP at random weights (timing only). {threads}")


if __name__ == "__main__":
    main()
