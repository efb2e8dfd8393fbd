"""LPIPS (Zhang et al., CVPR 2018), AlexNet variant, in plain torch with weights from local files.

LPIPS needs two sets of weights that cannot be downloaded on the project's machines:
- the AlexNet backbone (the ImageNet-trained `features` part of torchvision's AlexNet; its state
  dict keys are `features.{0,3,6,8,10}.{weight,bias}`), and
- the five linear heads of LPIPS v0.1 (the `lpips` PyPI package ships them as
  `lpips/weights/v0.1/alex.pth`, keys `lin{0..4}.model.1.weight`, shapes [1, C, 1, 1]).
Both may sit in one file (keys merged) or in two; prefixes such as `net.` or `module.` are ignored.
Without weights, `load_lpips` / `lpips` return None and the reason: the caller reports "no LPIPS"
rather than any substitute number under that name.

The network (written out because torchvision cannot be installed):
    x in [0, 1] -> 2x - 1 -> (x - shift) / scale          (LPIPS's ScalingLayer)
    conv 11x11/4 pad 2 (3->64)    relu  [tap 1]  maxpool 3/2
    conv 5x5 pad 2  (64->192)     relu  [tap 2]  maxpool 3/2
    conv 3x3 pad 1  (192->384)    relu  [tap 3]
    conv 3x3 pad 1  (384->256)    relu  [tap 4]
    conv 3x3 pad 1  (256->256)    relu  [tap 5]
    d = sum over taps of mean over pixels of  lin_l( (f_l(x)/|f_l(x)| - f_l(y)/|f_l(y)|)^2 )
with |.| the per-pixel channel norm (+1e-10). The smallest image this accepts is 31 x 31 pixels
(AlexNet's two pools need at least one output cell).
"""

from __future__ import annotations

import pathlib
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from vista import device as vista_device

CHANNELS = (64, 192, 384, 256, 256)
# (out, in, kernel, stride, padding) of AlexNet's five convolutions, torchvision's layout.
_CONVS = ((64, 3, 11, 4, 2), (192, 64, 5, 1, 2), (384, 192, 3, 1, 1), (256, 384, 3, 1, 1), (256, 256, 3, 1, 1))
_FEATURE_INDEX = (0, 3, 6, 8, 10)  # index of each conv in torchvision's alexnet.features
_SHIFT = (-0.030, -0.088, -0.188)
_SCALE = (0.458, 0.448, 0.450)
MIN_SIZE = 31


def _strip(key: str) -> str:
    for prefix in ("module.", "net."):
        if key.startswith(prefix):
            key = key[len(prefix) :]
    return key


def _load_state(path: pathlib.Path, what: str) -> dict[str, torch.Tensor]:
    if not path.is_file():
        raise FileNotFoundError(f"{what}: LPIPS weight file {str(path)!r} does not exist")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # pickle / zip errors of a corrupt or foreign file
        raise ValueError(f"{what}: {str(path)!r} is not a torch state dict ({error})") from error
    if isinstance(state, dict) and "state_dict" in state and isinstance(state["state_dict"], dict):
        state = state["state_dict"]
    if not isinstance(state, dict):
        raise ValueError(f"{what}: {str(path)!r} holds a {type(state).__name__}, expected a state dict")
    return {_strip(k): v for k, v in state.items() if isinstance(v, torch.Tensor)}


def _take(state: dict, key: str, shape: tuple[int, ...], source: str) -> torch.Tensor:
    if key not in state:
        raise ValueError(f"{source}: missing weight {key!r} (expected torchvision AlexNet / LPIPS v0.1 keys)")
    value = state[key].float()
    if tuple(value.shape) != shape:
        raise ValueError(f"{source}: weight {key!r} has shape {list(value.shape)}, expected {list(shape)}")
    return value


@dataclass
class LPIPSWeights:
    """Backbone conv weights / biases and the five linear heads ([C] each, non-negative in v0.1)."""

    conv_weights: list[torch.Tensor]
    conv_biases: list[torch.Tensor]
    heads: list[torch.Tensor]

    @classmethod
    def from_state(cls, state: dict[str, torch.Tensor], source: str = "state dict") -> "LPIPSWeights":
        weights, biases, heads = [], [], []
        for (out, inp, k, _, _), index in zip(_CONVS, _FEATURE_INDEX):
            weights.append(_take(state, f"features.{index}.weight", (out, inp, k, k), source))
            biases.append(_take(state, f"features.{index}.bias", (out,), source))
        for layer, channels in enumerate(CHANNELS):
            key = f"lin{layer}.model.1.weight" if f"lin{layer}.model.1.weight" in state else f"lin{layer}.weight"
            heads.append(_take(state, key, (1, channels, 1, 1), source).reshape(channels))
        return cls(weights, biases, heads)

    def state_dict(self) -> dict[str, torch.Tensor]:
        """The weights under the keys `from_state` reads (torchvision + LPIPS naming)."""
        state = {}
        for index, w, b in zip(_FEATURE_INDEX, self.conv_weights, self.conv_biases):
            state[f"features.{index}.weight"] = w
            state[f"features.{index}.bias"] = b
        for layer, head in enumerate(self.heads):
            state[f"lin{layer}.model.1.weight"] = head.reshape(1, -1, 1, 1)
        return state

    @classmethod
    def random(cls, seed: int = 0) -> "LPIPSWeights":
        """He-initialised backbone and uniform [0, 1) heads: for tests of the plumbing only."""
        gen = torch.Generator().manual_seed(seed)
        weights, biases = [], []
        for out, inp, k, _, _ in _CONVS:
            std = (2.0 / (inp * k * k)) ** 0.5
            weights.append(torch.randn(out, inp, k, k, generator=gen) * std)
            biases.append(torch.randn(out, generator=gen) * 0.01)
        heads = [torch.rand(c, generator=gen) for c in CHANNELS]
        return cls(weights, biases, heads)


class LPIPS:
    """The LPIPS distance with fixed weights on one device.

    Args:
        weights: an LPIPSWeights.
        device: torch device string (default vista.device.default()).
    """

    def __init__(self, weights: LPIPSWeights, device: str | None = None):
        self.device = vista_device.resolve(device)
        self.conv_weights = [w.to(self.device) for w in weights.conv_weights]
        self.conv_biases = [b.to(self.device) for b in weights.conv_biases]
        self.heads = [h.to(self.device).reshape(1, -1, 1, 1) for h in weights.heads]
        self.shift = torch.tensor(_SHIFT, device=self.device).reshape(1, 3, 1, 1)
        self.scale = torch.tensor(_SCALE, device=self.device).reshape(1, 3, 1, 1)

    @classmethod
    def from_files(cls, backbone: str | pathlib.Path, heads: str | pathlib.Path | None = None, device: str | None = None) -> "LPIPS":
        """Load from one file holding both weight sets, or a backbone file and a heads file.

        Raises FileNotFoundError for a missing file, ValueError for a file without the expected keys.
        """
        state = _load_state(pathlib.Path(backbone), "backbone")
        source = str(backbone)
        if heads is not None:
            state = {**state, **_load_state(pathlib.Path(heads), "heads")}
            source = f"{backbone} + {heads}"
        return cls(LPIPSWeights.from_state(state, source), device)

    def _features(self, x: torch.Tensor) -> list[torch.Tensor]:
        x = (2.0 * x - 1.0 - self.shift) / self.scale
        taps = []
        for layer, ((_, _, _, stride, pad), w, b) in enumerate(zip(_CONVS, self.conv_weights, self.conv_biases)):
            if layer in (1, 2):
                x = F.max_pool2d(x, kernel_size=3, stride=2)
            x = F.relu(F.conv2d(x, w, b, stride=stride, padding=pad))
            taps.append(x)
        return taps

    def __call__(self, pred, target) -> torch.Tensor:
        """LPIPS distance per image pair.

        Args:
            pred, target: [H, W, 3] or [N, H, W, 3] (channels last, the project's image layout) or
                [N, 3, H, W]; RGB in [0, 1]; numpy or torch; H, W >= 31.
        Returns:
            [N] distances (a 0-d tensor for single [H, W, 3] images), on this object's device.
        """
        a, single = self._prepare(pred, "pred")
        b, _ = self._prepare(target, "target")
        if a.shape != b.shape:
            raise ValueError(f"target: expected the shape of pred {list(a.shape)}, got {list(b.shape)}")
        with torch.no_grad():
            total = torch.zeros(a.shape[0], device=self.device)
            for fa, fb, head in zip(self._features(a), self._features(b), self.heads):
                na = fa / (fa.square().sum(dim=1, keepdim=True).sqrt() + 1e-10)
                nb = fb / (fb.square().sum(dim=1, keepdim=True).sqrt() + 1e-10)
                total += ((na - nb).square() * head).sum(dim=1).mean(dim=(1, 2))
        return total[0] if single else total

    def _prepare(self, image, name: str) -> tuple[torch.Tensor, bool]:
        x = torch.as_tensor(image).to(device=self.device, dtype=torch.float32)
        single = x.dim() == 3
        if single:
            x = x.unsqueeze(0)
        if x.dim() != 4:
            raise ValueError(f"{name}: expected [H, W, 3], [N, H, W, 3] or [N, 3, H, W], got {list(x.shape)}")
        if x.shape[-1] == 3 and x.shape[1] != 3:
            x = x.permute(0, 3, 1, 2)
        elif x.shape[1] != 3:
            raise ValueError(f"{name}: expected 3 colour channels, got shape {list(x.shape)}")
        if min(x.shape[2], x.shape[3]) < MIN_SIZE:
            raise ValueError(f"{name}: LPIPS (AlexNet) needs images of at least {MIN_SIZE}x{MIN_SIZE}, got {x.shape[2]}x{x.shape[3]}")
        if not bool(torch.isfinite(x).all()):
            raise ValueError(f"{name}: contains NaN or infinite values")
        return x.contiguous(), single


def load_lpips(backbone: str | None, heads: str | None = None, device: str | None = None) -> tuple[LPIPS | None, str | None]:
    """(LPIPS, None) when the weights load; (None, reason) when no path is set or a file is absent.

    A file that exists but holds the wrong weights still raises ValueError: that is a config error,
    not a missing optional resource.
    """
    if not backbone:
        return None, "LPIPS weights not configured (set lpips.backbone / lpips.heads to local AlexNet + LPIPS v0.1 files)"
    try:
        return LPIPS.from_files(pathlib.Path(backbone).expanduser(), pathlib.Path(heads).expanduser() if heads else None, device), None
    except FileNotFoundError as error:
        return None, str(error)


def lpips(pred, target, *, backbone: str | None = None, heads: str | None = None, device: str | None = None) -> tuple[torch.Tensor | None, str | None]:
    """One-shot LPIPS: (distances, None) or (None, reason why there is no LPIPS). See LPIPS.__call__."""
    model, reason = load_lpips(backbone, heads, device)
    if model is None:
        return None, reason
    return model(pred, target), None
