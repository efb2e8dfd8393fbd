"""Value checks of the rasterizer's inputs: NaN / inf and range flags in one report.

The report is one float array: one NaN / inf flag per input in INPUT_NAMES order, the three range
flags of RANGE_MESSAGES, then viewmat [16] and K [9] row-major (so the camera comes back to the
host in the same transfer). `value_report_torch` computes it with torch reductions;
`value_report_warp` / `launch_value_checks` with one kernel launch
(vista_kernels/splat_checks.py writes the same layout); `check_report` raises the ValueError of
the first problem it flags.

`value_report` uses the kernel on a GPU and the torch reductions on the CPU (why:
docs/decisions.md, vista/splat/renderer.py); the tests compare the two on the CPU.
"""

from __future__ import annotations

import numpy as np
import torch
import warp as wp

from vista import device as vista_device
from vista_kernels import splat_checks

INPUT_NAMES = ("means", "quats", "scales", "opacities", "colors", "features", "background", "viewmat", "K")
RANGE_MESSAGES = (
    "scales: expected positive values (scales, not log-scales)",
    "opacities: expected values in [0, 1] (opacities, not logits)",
    "quats: expected non-zero quaternions (w, x, y, z)",
)
NUM_FLAGS = len(INPUT_NAMES) + len(RANGE_MESSAGES)

_arr = vista_device.warp_view


def value_report_torch(means, quats, scales, opacities, colors, features, background, viewmat, K) -> np.ndarray:
    """[NUM_FLAGS + 25] float64 report of the value checks (layout above), in torch.

    Rules: a NaN / inf element flags its input (features may be None); among the finite values,
    scales must be > 0 and opacities in [0, 1]; quaternions need a non-zero float32 squared norm
    (one whose components all square to zero cannot be normalised).
    """
    inputs = (means, quats, scales, opacities, colors, features, background, viewmat, K)  # INPUT_NAMES order
    # A sum is non-finite iff an element is or the sum overflows (re-checked exactly below): one
    # read of each tensor and no [N, F]-sized temporary.
    flags = [torch.zeros((), dtype=torch.bool, device=means.device) if t is None else ~torch.isfinite(t.sum())
             for t in inputs]
    flags += [((scales <= 0) & torch.isfinite(scales)).any(),
              (((opacities < 0) | (opacities > 1)) & torch.isfinite(opacities)).any(),
              ((quats * quats).sum(dim=-1) == 0).any()]
    report = torch.cat([torch.stack(flags).float(), viewmat.flatten(), K.flatten()]).cpu().double().numpy()
    for slot, t in enumerate(inputs):
        if report[slot] and bool(torch.isfinite(t).all()):
            report[slot] = 0.0
    return report


def check_report(report: np.ndarray) -> None:
    """Raise the ValueError of the first problem a value-check report (layout above) flags."""
    problems = [f"{name}: contains NaN or infinite values" for name, bad in zip(INPUT_NAMES, report) if bad]
    problems += [message for message, bad in zip(RANGE_MESSAGES, report[len(INPUT_NAMES):NUM_FLAGS]) if bad]
    if problems:
        raise ValueError(problems[0])


def value_report(*inputs) -> np.ndarray:
    """value_report_torch's report; on a GPU from one kernel launch (`value_report_warp`)."""
    if inputs[0].device.type == "cuda" and value_report_threads(*inputs) < 2**31:  # a launch's thread limit
        return value_report_warp(*inputs)
    return value_report_torch(*inputs)


def value_report_threads(means, quats, scales, opacities, colors, features, *_) -> int:
    """Threads of flag_invalid_inputs: one per element of the inputs laid end to end."""
    return splat_checks.CAMERA_ELEMENTS + means.shape[0] * 11 + colors.numel() + (0 if features is None else features.numel())


def value_report_warp(means, quats, scales, opacities, colors, features, background, viewmat, K) -> np.ndarray:
    """value_report_torch's report from one kernel launch and one device-to-host copy."""
    return launch_value_checks(means, quats, scales, opacities, colors, features, background, viewmat, K).cpu().double().numpy()


def deferred_value_report(means, quats, scales, opacities, colors, features, background) -> torch.Tensor:
    """The value checks of everything but the (host-checked) camera, queued: a device tensor.

    The CPU computes the torch report at once but is checked at the same later point as a GPU's,
    so the tests run the deferred path's control flow on the CPU."""
    if means.device.type != "cuda" or value_report_threads(means, quats, scales, opacities, colors, features) >= 2**31:
        report = value_report_torch(means, quats, scales, opacities, colors, features, background,
                                    torch.eye(4, device=means.device), torch.eye(3, device=means.device))
        return torch.as_tensor(report, dtype=torch.float32, device=means.device)
    return launch_value_checks(means, quats, scales, opacities, colors, features, background, None, None)


def launch_value_checks(means, quats, scales, opacities, colors, features, background, viewmat, K) -> torch.Tensor:
    """flag_invalid_inputs' report [REPORT_SIZE] on the device (viewmat / K None: not checked)."""
    n = means.shape[0]
    arrays = splat_checks.SplatInputArrays()
    arrays.means, arrays.quats, arrays.scales = _arr(means.view(-1)), _arr(quats.view(-1)), _arr(scales.view(-1))
    arrays.opacities, arrays.colors, arrays.background = _arr(opacities), _arr(colors.view(-1)), _arr(background)
    empty = torch.empty(0, device=means.device)
    arrays.viewmat = _arr(empty if viewmat is None else viewmat.view(-1))
    arrays.K = _arr(empty if K is None else K.view(-1))
    if features is None:
        features = torch.empty(0, device=means.device)
    arrays.features = _arr(features.view(-1))
    arrays.n = n
    arrays.color_width = colors[0].numel() if n else 0
    report = torch.zeros(splat_checks.REPORT_SIZE, device=means.device)
    threads = value_report_threads(means, quats, scales, opacities, colors, features)
    with vista_device.torch_stream(str(means.device)):
        wp.launch(splat_checks.flag_invalid_inputs, dim=threads, inputs=[arrays], outputs=[_arr(report)],
                  device=vista_device.warp_device(means.device))
    return report
