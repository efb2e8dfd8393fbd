"""Distillation targets of the semantic field: sampled pixels lifted to world points by the
rendered depth, the image's dense features bilinearly sampled at those pixels, and a weight that
is 0 for invalid samples.

Conventions (DESIGN.md), shared with the torch twin `distillation_targets_torch` in
vista/semantic/field.py: OpenCV camera, c2w camera-to-world; pixel (i, j) of the H x W image is
sampled at its centre (j + 0.5, i + 0.5), for the depth lift and for the h x w feature grid,
whose cell (a, b) is centred at pixel ((b + 0.5) W / w, (a + 0.5) H / h); between cell centres
the features are bilinear, beyond the outer centres the edge cells extend (torch grid_sample with
padding_mode="border", align_corners=False). A sample is invalid when its depth is not finite or
not positive (its point is then the camera centre) or when its point lies outside the field's
closed box [lower, upper].
"""

import warp as wp

from vista_kernels.camera import Pinhole, pixel_direction_camera, transform_point


@wp.struct
class TargetFrame:
    """One frame's inputs: camera, rendered depth, dense features and the field's box."""

    camera: Pinhole  # K and the image size H x W (of the depth)
    c2w: wp.mat44  # camera-to-world
    depth: wp.array2d(dtype=wp.float32)  # [H, W] z-depth, metres
    features: wp.array3d(dtype=wp.float32)  # [h, w, l] dense image features
    lower: wp.array(dtype=wp.vec3)  # [1] the field's box, metres
    upper: wp.array(dtype=wp.vec3)  # [1]


@wp.func
def cell_interpolation(centre: float, image_size: int, cells: int):
    """(first cell, second cell, weight of the second) of the pixel coordinate `centre` on an
    axis of `cells` feature cells spread over `image_size` pixels, edge cells extended."""
    u = wp.clamp(centre * float(cells) / float(image_size) - 0.5, 0.0, float(cells - 1))
    first = wp.min(int(wp.floor(u)), wp.max(cells - 2, 0))
    second = wp.min(first + 1, cells - 1)
    return first, second, u - float(first)


@wp.kernel
def gather_distillation_targets(
    frame: TargetFrame,
    pixels: wp.array(dtype=wp.int32),
    channels_per_thread: int,
    points: wp.array(dtype=wp.vec3),
    targets: wp.array2d(dtype=wp.float32),
    weights: wp.array(dtype=wp.float32),
):
    """Lift, bounds-test and feature-sample R pixels of one frame.

    Launch: dim = (R, ceil(l / channels_per_thread)); thread (r, k) writes the channels
    [k * channels_per_thread, (k + 1) * channels_per_thread) of sample r, and thread (r, 0) also
    its point and weight (one thread per sample on the CPU, one per channel on a GPU, where
    neighbouring threads then read and write neighbouring channels).
    Inputs: pixels [R] flat indices row * W + col; an index outside [0, H * W) gives weight 0,
    target 0 and point (0, 0, 0) (memory stays in bounds).
    Outputs: points [R] vec3 world points; targets [R, l]; weights [R] 1 (valid) or 0
    (every entry written).
    """
    sample, chunk = wp.tid()
    height = frame.camera.height
    width = frame.camera.width
    pixel = pixels[sample]
    in_image = pixel >= 0 and pixel < height * width
    pixel = wp.where(in_image, pixel, 0)
    row = pixel // width
    col = pixel - row * width
    px = float(col) + 0.5
    py = float(row) + 0.5
    if chunk == 0:
        z = frame.depth[row, col]
        valid = in_image and wp.isfinite(z) and z > 0.0
        z = wp.where(valid, z, 0.0)
        point = transform_point(frame.c2w, pixel_direction_camera(frame.camera, px, py) * z)
        lower = frame.lower[0]
        upper = frame.upper[0]
        inside_x = point[0] >= lower[0] and point[0] <= upper[0]
        inside_y = point[1] >= lower[1] and point[1] <= upper[1]
        inside_z = point[2] >= lower[2] and point[2] <= upper[2]
        valid = valid and inside_x and inside_y and inside_z
        points[sample] = wp.where(in_image, point, wp.vec3(0.0))
        weights[sample] = wp.where(valid, 1.0, 0.0)
    a0, a1, fa = cell_interpolation(py, height, frame.features.shape[0])
    b0, b1, fb = cell_interpolation(px, width, frame.features.shape[1])
    w00 = (1.0 - fa) * (1.0 - fb)
    w01 = (1.0 - fa) * fb
    w10 = fa * (1.0 - fb)
    w11 = fa * fb
    begin = chunk * channels_per_thread
    end = wp.min(begin + channels_per_thread, frame.features.shape[2])
    for c in range(begin, end):
        value = (
            w00 * frame.features[a0, b0, c]
            + w01 * frame.features[a0, b1, c]
            + w10 * frame.features[a1, b0, c]
            + w11 * frame.features[a1, b1, c]
        )
        targets[sample, c] = wp.where(in_image, value, 0.0)
