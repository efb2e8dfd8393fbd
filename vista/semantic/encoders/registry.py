"""Encoders by name: the registry the factories and the encoder configs (configs/encoder/*.yaml) use.

    image = image_encoder("label-text", patch_size=8)       # IMAGE_ENCODERS[name](**options)
    text = text_encoder("minilm")                           # TEXT_ENCODERS[name](**options)
    image, text = encoders_from_config(cfg.encoder, labels=scene.labels)

A new encoder is one module with its class and one line here (plus its YAML).
"""

from __future__ import annotations

from vista.semantic.encoders.base import ImageEncoder, TextEncoder
from vista.semantic.encoders.clip import CLIPImageEncoder, CLIPTextEncoder
from vista.semantic.encoders.label_text import LabelTextEncoder
from vista.semantic.encoders.minilm import MiniLMTextEncoder

__all__ = ["IMAGE_ENCODERS", "TEXT_ENCODERS", "encoders_from_config", "image_encoder", "text_encoder"]

IMAGE_ENCODERS: dict[str, type[ImageEncoder]] = {"label-text": LabelTextEncoder, "clip": CLIPImageEncoder}
TEXT_ENCODERS: dict[str, type[TextEncoder]] = {"minilm": MiniLMTextEncoder, "clip": CLIPTextEncoder}


def image_encoder(name: str, **options) -> ImageEncoder:
    """Build an image encoder by name ("label-text" or "clip"); options go to its constructor."""
    if name not in IMAGE_ENCODERS:
        raise ValueError(f"image encoder name: expected one of {list(IMAGE_ENCODERS)}, got {name!r}")
    return IMAGE_ENCODERS[name](**options)


def text_encoder(name: str, **options) -> TextEncoder:
    """Build a text encoder by name ("minilm" or "clip"); options go to its constructor."""
    if name not in TEXT_ENCODERS:
        raise ValueError(f"text encoder name: expected one of {list(TEXT_ENCODERS)}, got {name!r}")
    return TEXT_ENCODERS[name](**options)


def encoders_from_config(config, *, labels=None, device: str | None = None) -> tuple[ImageEncoder, TextEncoder]:
    """The (image, text) encoder pair of a configs/encoder/*.yaml mapping.

    Args:
        config: mapping with `name` (image side), `text` (text side) and the encoder's options.
        labels: the scene's label table (label-text only).
        device: default vista.device.default().

    Returns:
        (ImageEncoder, TextEncoder) sharing one feature space (label-text reuses the text model).
    """
    options = dict(config)
    name = options.pop("name", None)
    text_name = options.pop("text", None)
    if name is None:
        raise ValueError(f"encoder config: expected a 'name' (one of {list(IMAGE_ENCODERS)})")
    if name == "label-text":
        text = text_encoder(text_name or "minilm", device=device)
        return LabelTextEncoder(labels, text_encoder=text, device=device, **options), text
    image = image_encoder(name, device=device, **options)
    if text_name not in (None, name):
        raise ValueError(
            f"encoder config: text: the {name!r} image encoder pairs with its own text side, got {text_name!r}"
        )
    return image, image.text_encoder()
