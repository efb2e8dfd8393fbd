"""Batched trajectory scoring for VISTA-Score (paper eq. 5).

A batch of T trajectories of P waypoints is scored as T * P cameras: `accumulate_camera_gains`
(vista_kernels/voxel.py) casts every ray of every camera in one launch and leaves per-camera partial
sums of (gain, relevance); `score_trajectories` turns them into per-camera means and the
discounted sum G = sum_k gamma^(P-k) (c G_I(x_k) + G_S(x_k)), k = 1..P, in a fixed summation order
(deterministic on every device).
"""

import warp as wp

# Nothing here is differentiated: skip generating adjoints.
wp.set_module_options({"enable_backward": False})


@wp.kernel
def score_trajectories(
    partial: wp.array(dtype=wp.vec2),
    lanes: int,
    rays_per_camera: int,
    waypoints: int,
    c: float,
    gamma: float,
    scores: wp.array(dtype=wp.float32),
    gains: wp.array(dtype=wp.float32),
    semantics: wp.array(dtype=wp.float32),
):
    """Discounted VISTA score of each trajectory from its cameras' partial gain sums.

    Launch dim: T. partial: [T * P * lanes] (camera t * P + k - 1 holds waypoint k of trajectory t);
    scores (out): [T]; gains, semantics (out): [T * P] per-camera G_I and G_S.
    """
    t = wp.tid()
    scale = 1.0 / float(rays_per_camera)
    total = float(0.0)
    weight = float(1.0)
    # Walk from the last waypoint (weight gamma^0) back to the first (gamma^(P-1)).
    for back in range(waypoints):
        camera = t * waypoints + (waypoints - 1 - back)
        sums = wp.vec2(0.0, 0.0)
        for lane in range(lanes):
            sums += partial[camera * lanes + lane]
        g_i = sums[0] * scale
        g_s = sums[1] * scale
        gains[camera] = g_i
        semantics[camera] = g_s
        total += weight * (c * g_i + g_s)
        weight *= gamma
    scores[t] = total
