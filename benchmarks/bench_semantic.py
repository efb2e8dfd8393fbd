"""Semantic stage timings: hash-grid kernels vs the torch twin, field training step, evaluation of
1M points, and encoder throughput.

    python -m benchmarks.bench_semantic --device cuda:0 --record      # GPU sizes
    python -m benchmarks.bench_semantic --device cpu --small --threads 1 --record  # CPU sizes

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
from vista.semantic.field import FieldConfig, TrainerConfig, make_field_trainer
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

    set_offline_environment()
    import tempfile

    from vista.semantic.clip import CLIPImageEncoder
    from vista.semantic.encoders import _disable_hub_kernels

    _disable_hub_kernels()
    from transformers import CLIPConfig, CLIPModel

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
    args = options.parse_args()
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    device = vista_device.resolve(args.device)
    threads = f"torch CPU threads: {torch.get_num_threads()}."
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    repeats, warmup = args.repeats, args.warmup
    kernel_rows = bench_hashgrid(device, args.small, repeats, warmup)
    report("semantic: hash-grid encoding (L=16, F=2, T=2^19)", device,
           table(["operation", "points", "ms"], kernel_rows), args.record, notes=threads)
    field_rows = bench_field(device, args.small, repeats, warmup)
    report("semantic: field training and evaluation (l=384)", device,
           table(["operation", "points", "ms"], field_rows), args.record, notes=threads)
    encoder_rows = bench_encoders(device, args.small, repeats, warmup)
    report("semantic: encoder throughput", device,
           table(["encoder", "batch", "ms", "frames/s"], encoder_rows), args.record,
           notes=f"CLIP at random weights (timing only). {threads}")


if __name__ == "__main__":
    main()
