"""The CLIP encoders on a tiny randomly initialised CLIPModel saved to a temporary directory."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from vista.semantic.encoders import image_encoder, set_offline_environment, text_encoder


def _byte_alphabet() -> list[str]:
    """The 256 printable stand-ins byte-level BPE uses for bytes (GPT-2 / CLIP convention)."""
    printable = list(range(ord("!"), ord("~") + 1)) + list(range(ord("¡"), ord("¬") + 1)) + list(range(ord("®"), ord("ÿ") + 1))
    codes = printable[:]
    extra = 0
    for byte in range(256):
        if byte not in printable:
            codes.append(256 + extra)
            extra += 1
    return [chr(code) for code in codes]


MERGES = [("s", "o"), ("so", "f"), ("sof", "a</w>"), ("c", "h"), ("ch", "a")]


@pytest.fixture(scope="module")
def clip_dir(tmp_path_factory):
    set_offline_environment()
    from transformers import CLIPConfig, CLIPModel, CLIPTokenizer

    vocab = {"<|startoftext|>": 0, "<|endoftext|>": 1}
    for suffix in ("", "</w>"):
        for char in _byte_alphabet():
            vocab[char + suffix] = len(vocab)
    for left, right in MERGES:
        vocab[left + right] = len(vocab)
    tokenizer = CLIPTokenizer(vocab=vocab, merges=MERGES)
    config = CLIPConfig(
        text_config=dict(
            vocab_size=len(vocab), hidden_size=32, intermediate_size=64, num_hidden_layers=2,
            num_attention_heads=4, max_position_embeddings=16, bos_token_id=0, eos_token_id=1, pad_token_id=1,
        ),
        vision_config=dict(
            hidden_size=32, intermediate_size=64, num_hidden_layers=3, num_attention_heads=4, image_size=32, patch_size=8,
        ),
        projection_dim=24,
    )
    torch.manual_seed(0)
    model = CLIPModel(config).eval()
    path = tmp_path_factory.mktemp("tiny-clip")
    model.save_pretrained(path)
    tokenizer.save_pretrained(path)
    return path, model


def _images(seed: int) -> torch.Tensor:
    return torch.rand(2, 48, 64, 3, generator=torch.Generator().manual_seed(seed))


def test_missing_weights_name_the_path(tmp_path):
    missing = tmp_path / "no-such-clip"
    with pytest.raises(FileNotFoundError, match="no-such-clip"):
        image_encoder("clip", path=missing, device="cpu")
    with pytest.raises(FileNotFoundError, match="config.json"):
        text_encoder("clip", path=tmp_path, device="cpu")
    with pytest.raises(ValueError, match="path"):
        image_encoder("clip", device="cpu")


def test_open_clip_backend_is_optional(clip_dir, tmp_path):
    checkpoint = tmp_path / "open_clip.bin"
    checkpoint.write_bytes(b"")
    try:
        import open_clip  # noqa: F401
    except ImportError:
        with pytest.raises(ImportError, match="open_clip"):
            image_encoder("clip", path=checkpoint, backend="open_clip", model_name="ViT-B-16", device="cpu")
    with pytest.raises(ValueError, match="backend"):
        image_encoder("clip", path=clip_dir[0], backend="jax", device="cpu")


def test_dense_features_shape_norm_determinism(clip_dir):
    path, _ = clip_dir
    encoder = image_encoder("clip", path=path, device="cpu")
    assert encoder.dim == 24 and encoder.input_size(48, 64) == (32, 40)
    features = encoder.encode(_images(0))
    assert features.shape == (2, 4, 5, 24)
    torch.testing.assert_close(features.norm(dim=-1), torch.ones(2, 4, 5))
    torch.testing.assert_close(encoder.encode(_images(0)), features)  # deterministic
    flat = features[0].reshape(-1, 24)
    off_diagonal = (flat @ flat.T)[~torch.eye(20, dtype=torch.bool)]
    assert float(off_diagonal.max()) < 0.999  # patches differ: a dense grid, not one vector
    single = encoder.encode(_images(0)[1])  # [H, W, 3] -> batch of one
    torch.testing.assert_close(single[0], features[1], atol=1e-5, rtol=1e-5)


def test_dense_path_is_maskclip_value_embedding(clip_dir):
    """Our dense tokens equal the last block's attention restricted to self-attention (HF code)."""
    path, model = clip_dir
    encoder = image_encoder("clip", path=path, device="cpu")
    images = _images(1)
    pixels = F.interpolate(images.permute(0, 3, 1, 2), size=(32, 40), mode="bilinear", align_corners=False, antialias=True)
    mean = torch.tensor([0.48145466, 0.4578275, 0.40821073]).view(1, 3, 1, 1)
    std = torch.tensor([0.26862954, 0.26130258, 0.27577711]).view(1, 3, 1, 1)
    with torch.no_grad():
        outputs = model.vision_model(pixel_values=(pixels - mean) / std, output_hidden_states=True, interpolate_pos_encoding=True)
        before_last = outputs.hidden_states[-2]  # input of the last encoder block
        last = model.vision_model.encoder.layers[-1]
        tokens = before_last.shape[1]
        diagonal_only = torch.full((tokens, tokens), float("-inf"))
        diagonal_only.fill_diagonal_(0.0)
        attended = last.self_attn(hidden_states=last.layer_norm1(before_last), attention_mask=diagonal_only[None, None].expand(2, 1, -1, -1))[0]
        expected = model.visual_projection(model.vision_model.post_layernorm(attended[:, 1:]))
    expected = F.normalize(expected, dim=-1).reshape(2, 4, 5, 24)
    torch.testing.assert_close(encoder.encode(images), expected, atol=1e-5, rtol=1e-4)


def test_dense_features_follow_local_content(clip_dir):
    path, _ = clip_dir
    encoder = image_encoder("clip", path=path, device="cpu")
    base = _images(2)
    edited = base.clone()
    edited[:, :24, :32] = torch.rand(2, 24, 32, 3, generator=torch.Generator().manual_seed(9))  # top-left quarter
    change = 1.0 - (encoder.encode(base) * encoder.encode(edited)).sum(-1)  # [2, 4, 5]
    assert float(change[:, :2, :2].mean()) > 2.0 * float(change[:, 2:, 3:].mean())


def test_text_side_tokenises_and_embeds(clip_dir):
    path, model = clip_dir
    encoder = text_encoder("clip", path=path, device="cpu")
    tokens = encoder.tokenize(["a sofa", "c"])
    # <|startoftext|>, 'a</w>', 'sofa</w>', <|endoftext|>, padded with <|endoftext|> (masked)
    assert tokens["input_ids"][0, 0] == 0 and tokens["input_ids"][0, 3] == 1
    assert tokens["attention_mask"].tolist() == [[1, 1, 1, 1], [1, 1, 1, 0]]
    embeddings = encoder.encode(["a sofa", "c", "a sofa"])
    assert embeddings.shape == (3, 24)
    torch.testing.assert_close(embeddings.norm(dim=-1), torch.ones(3))
    torch.testing.assert_close(embeddings[0], embeddings[2])
    torch.testing.assert_close(encoder.encode(["a sofa"])[0], embeddings[0], atol=1e-5, rtol=1e-5)  # padding-independent
    with torch.no_grad():
        ids = torch.tensor([[0, tokens["input_ids"][0, 1], tokens["input_ids"][0, 2], 1]])
        reference = model.get_text_features(input_ids=ids)
    reference = reference if isinstance(reference, torch.Tensor) else reference.pooler_output
    torch.testing.assert_close(embeddings[0], F.normalize(reference[0], dim=0), atol=1e-5, rtol=1e-5)
    assert image_encoder("clip", path=path, device="cpu").text_encoder().dim == 24


def test_encoder_config_builds_the_clip_pair(clip_dir):
    import pathlib

    from omegaconf import OmegaConf

    from vista.semantic.encoders import encoders_from_config

    config = OmegaConf.load(pathlib.Path(__file__).resolve().parents[1] / "configs" / "encoder" / "clip.yaml")
    config.path = str(clip_dir[0])
    image, text = encoders_from_config(config, device="cpu")
    assert image.dim == text.dim == 24
    assert image.encode(_images(0)).shape == (2, 4, 5, 24) and text.encode(["a sofa"]).shape == (1, 24)


class _Block(torch.nn.Module):
    """open_clip's ResidualAttentionBlock layout: ln_1, attn (nn.MultiheadAttention), ln_2, mlp."""

    def __init__(self, width: int, heads: int, batch_first: bool):
        super().__init__()
        self.ln_1 = torch.nn.LayerNorm(width)
        self.attn = torch.nn.MultiheadAttention(width, heads, batch_first=batch_first)
        self.ln_2 = torch.nn.LayerNorm(width)
        self.mlp = torch.nn.Sequential(torch.nn.Linear(width, 4 * width), torch.nn.GELU(), torch.nn.Linear(4 * width, width))

    def forward(self, x, attn_mask=None):
        y = self.ln_1(x)
        x = x + self.attn(y, y, y, need_weights=False, attn_mask=attn_mask)[0]
        return x + self.mlp(self.ln_2(x))


def _fake_open_clip(batch_first: bool):
    """A stand-in `open_clip` module exposing the attributes of its VisionTransformer."""
    import types

    width, patch, side, out = 32, 8, 4, 16

    class Visual(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.conv1 = torch.nn.Conv2d(3, width, patch, patch, bias=False)
            self.class_embedding = torch.nn.Parameter(torch.randn(width))
            self.positional_embedding = torch.nn.Parameter(torch.randn(side * side + 1, width))
            self.ln_pre, self.ln_post = torch.nn.LayerNorm(width), torch.nn.LayerNorm(width)
            self.transformer = torch.nn.Module()
            self.transformer.resblocks = torch.nn.ModuleList([_Block(width, 4, batch_first) for _ in range(3)])
            self.transformer.batch_first = batch_first
            self.proj = torch.nn.Parameter(torch.randn(width, out) / width**0.5)
            self.image_size, self.output_dim = (side * patch, side * patch), out

    class Model(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.visual = Visual()
            self.token_embedding = torch.nn.Embedding(100, out)
            self.context_length = 8

        def encode_text(self, tokens):
            return self.token_embedding(tokens).mean(dim=1)

    def create_model_and_transforms(name, pretrained=None, device="cpu"):
        assert pretrained is not None
        torch.manual_seed(0)
        return Model().to(device).eval(), None, None

    def get_tokenizer(name):
        return lambda texts: torch.tensor([[len(word) % 100 for word in text.split()][:8] + [0] * (8 - len(text.split())) for text in texts])

    return types.SimpleNamespace(create_model_and_transforms=create_model_and_transforms, get_tokenizer=get_tokenizer)


@pytest.mark.parametrize("batch_first", [True, False])
def test_open_clip_dense_path_is_maskclip(monkeypatch, tmp_path, batch_first):
    import sys

    fake = _fake_open_clip(batch_first)
    monkeypatch.setitem(sys.modules, "open_clip", fake)
    checkpoint = tmp_path / f"vit-{batch_first}.bin"
    checkpoint.write_bytes(b"weights")
    encoder = image_encoder("clip", path=checkpoint, backend="open_clip", model_name="ViT-fake", short_side=32, device="cpu")
    images = torch.rand(2, 32, 32, 3, generator=torch.Generator().manual_seed(3))
    features = encoder.encode(images)
    assert features.shape == (2, 4, 4, 16) and encoder.dim == 16
    visual = encoder._loaded.model.visual
    mean = torch.tensor([0.48145466, 0.4578275, 0.40821073]).view(1, 3, 1, 1)
    std = torch.tensor([0.26862954, 0.26130258, 0.27577711]).view(1, 3, 1, 1)
    with torch.no_grad():  # reference: the last block's attention restricted to each token itself
        x = visual.conv1((images.permute(0, 3, 1, 2) - mean) / std).flatten(2).transpose(1, 2)
        x = torch.cat([visual.class_embedding.expand(2, 1, -1), x], dim=1) + visual.positional_embedding
        x = visual.ln_pre(x)
        x = x if batch_first else x.transpose(0, 1)
        for block in visual.transformer.resblocks[:-1]:
            x = block(x)
        last = visual.transformer.resblocks[-1]
        mask = torch.full((17, 17), float("-inf")).fill_diagonal_(0.0)
        y = last.ln_1(x)
        attended = last.attn(y, y, y, need_weights=False, attn_mask=mask)[0]
        attended = attended if batch_first else attended.transpose(0, 1)
        expected = F.normalize(visual.ln_post(attended[:, 1:]) @ visual.proj, dim=-1).reshape(2, 4, 4, 16)
    torch.testing.assert_close(features, expected, atol=1e-5, rtol=1e-4)
    text = encoder.text_encoder()
    embeddings = text.encode(["a sofa", "a wooden chair"])
    expected_text = F.normalize(encoder._loaded.model.encode_text(fake.get_tokenizer("ViT-fake")(["a sofa", "a wooden chair"])), dim=-1)
    torch.testing.assert_close(embeddings, expected_text.detach())
