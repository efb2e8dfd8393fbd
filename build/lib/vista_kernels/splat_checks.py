"""Input validation of the rasterizer in one pass: NaN / inf and range flags of every input.

One launch replaces a dozen reductions, and its output (flags followed by copies of viewmat and
K, which the camera struct needs on the host) comes back in the one device-to-host transfer that
validation costs on a GPU. Flags are written as 1.0 with plain stores: every writer of a flag
writes the same value, so the race is benign and no atomics are needed.
"""

import warp as wp

# Slots of `report`, in the layout of vista/splat/reference.py (INPUT_NAMES, then RANGE_MESSAGES).
(FLAG_MEANS, FLAG_QUATS, FLAG_SCALES, FLAG_OPACITIES, FLAG_COLORS, FLAG_FEATURES, FLAG_BACKGROUND, FLAG_VIEWMAT,
 FLAG_K, FLAG_SCALE_NOT_POSITIVE, FLAG_OPACITY_RANGE, FLAG_QUAT_ZERO) = (wp.constant(slot) for slot in range(12))
NUM_FLAGS = 12
REPORT_SIZE = NUM_FLAGS + 16 + 9  # flags, viewmat (row-major), K (row-major)
CAMERA_ELEMENTS = 16 + 9 + 3  # viewmat, K, background: the first threads of flag_invalid_inputs


@wp.struct
class SplatInputArrays:
    """Flat float32 views of the rasterizer inputs (row-major)."""

    means: wp.array(dtype=wp.float32)  # [N * 3]
    quats: wp.array(dtype=wp.float32)  # [N * 4]
    scales: wp.array(dtype=wp.float32)  # [N * 3]
    opacities: wp.array(dtype=wp.float32)  # [N]
    colors: wp.array(dtype=wp.float32)  # [N * C], C = 3 (RGB) or 3 K (SH)
    features: wp.array(dtype=wp.float32)  # [N * F], F >= 0
    background: wp.array(dtype=wp.float32)  # [3]
    viewmat: wp.array(dtype=wp.float32)  # [16]
    K: wp.array(dtype=wp.float32)  # [9]
    n: int
    color_width: int  # C (the features take the rest of the layout)


@wp.kernel
def flag_invalid_inputs(inputs: SplatInputArrays, report: wp.array(dtype=wp.float32)):
    """Set the flag of every input with a NaN / inf or out-of-range value; copy viewmat and K.

    Launch dim: CAMERA_ELEMENTS + N (11 + C + F), one thread per element of the inputs laid end to end
    (viewmat, K, background, means, quats, scales, opacities, colors, features), so reads are
    coalesced on a GPU. Inputs: the flat views above (viewmat and K may be empty: a camera
    checked on the host; their report slots stay 0). Output: report [REPORT_SIZE], zeroed by the
    caller: flags [NUM_FLAGS] (1.0 = bad), then viewmat [16], then K [9], row-major.
    Ranges, among finite values: scales > 0, opacities in [0, 1]; quaternions with a non-zero
    squared norm (the thread of a quaternion's first component checks the four).
    """
    i = wp.tid()
    n = inputs.n
    if i < 25 and inputs.viewmat.shape[0] == 0:  # camera checked on the host (deferred report)
        return
    if i < 16:
        v = inputs.viewmat[i]
        report[NUM_FLAGS + i] = v
        if not wp.isfinite(v):
            report[FLAG_VIEWMAT] = 1.0
        return
    i -= 16
    if i < 9:
        k = inputs.K[i]
        report[NUM_FLAGS + 16 + i] = k
        if not wp.isfinite(k):
            report[FLAG_K] = 1.0
        return
    i -= 9
    if i < 3:
        if not wp.isfinite(inputs.background[i]):
            report[FLAG_BACKGROUND] = 1.0
        return
    i -= 3
    if i < 3 * n:
        if not wp.isfinite(inputs.means[i]):
            report[FLAG_MEANS] = 1.0
        return
    i -= 3 * n
    if i < 4 * n:
        if not wp.isfinite(inputs.quats[i]):
            report[FLAG_QUATS] = 1.0
        if i % 4 == 0:
            q = inputs.quats
            if q[i] * q[i] + q[i + 1] * q[i + 1] + q[i + 2] * q[i + 2] + q[i + 3] * q[i + 3] == 0.0:
                report[FLAG_QUAT_ZERO] = 1.0
        return
    i -= 4 * n
    if i < 3 * n:
        s = inputs.scales[i]
        if not wp.isfinite(s):
            report[FLAG_SCALES] = 1.0
        elif s <= 0.0:
            report[FLAG_SCALE_NOT_POSITIVE] = 1.0
        return
    i -= 3 * n
    if i < n:
        o = inputs.opacities[i]
        if not wp.isfinite(o):
            report[FLAG_OPACITIES] = 1.0
        elif o < 0.0 or o > 1.0:
            report[FLAG_OPACITY_RANGE] = 1.0
        return
    i -= n
    if i < inputs.color_width * n:
        if not wp.isfinite(inputs.colors[i]):
            report[FLAG_COLORS] = 1.0
        return
    i -= inputs.color_width * n
    if not wp.isfinite(inputs.features[i]):
        report[FLAG_FEATURES] = 1.0
