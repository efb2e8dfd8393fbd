"""Multi-resolution hash-grid encoding (Instant-NGP) over Warp kernels, with a pure-torch twin.

Three layers, as in gsplat: `HashGridLayout` (the per-level resolutions and table blocks),
`encode_hashgrid(positions, table, layout)` (a `torch.autograd.Function` over the Warp kernels in
vista_kernels/hashgrid.py, differentiable in the table and in the positions) and
`encode_hashgrid_torch` (the same numbers with torch ops, for the tests and as a fallback
backend). `HashGridEncoding` is the nn.Module holding the table.

Decisions where Instant-NGP leaves a choice (see vista_kernels/hashgrid.py for the index layout):
- Level resolutions R_l = floor(N_min * b^l) with b = exp((ln N_max - ln N_min) / (L - 1)).
- A level is dense when (R_l + 1)^3 <= T and then owns exactly (R_l + 1)^3 rows; hashed levels
  own T rows. The table is one [E, F] float32 parameter (Instant-NGP stores fp16).
- Table entries start uniform in [-1e-4, 1e-4] (Instant-NGP's initialisation), seeded.
- Positions are expected in the unit cube; outside it they are clamped (the field maps its
  world bounds to the cube and reports out-of-bounds points itself).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import warp as wp

from vista_kernels import hashgrid as hashgrid_kernels
from vista import device as vista_device
from vista.checks import check_positive, check_shape

_PRIME_Y = 2654435761
_PRIME_Z = 805459861


@dataclass(frozen=True)
class HashGridLayout:
    """Per-level geometry of a hash grid.

    Attributes:
        resolutions: R_l for every level (cells per axis).
        offsets: first table row of every level.
        sizes: rows owned by every level.
        dense: whether each level is indexed densely (else spatially hashed).
        features: F, features per level.
    """

    resolutions: tuple[int, ...]
    offsets: tuple[int, ...]
    sizes: tuple[int, ...]
    dense: tuple[bool, ...]
    features: int

    @classmethod
    def create(
        cls, levels: int, features: int, log2_table_size: int, base_resolution: int, max_resolution: int
    ) -> HashGridLayout:
        """Instant-NGP layout: `levels` resolutions growing geometrically from base to max."""
        for value, name in (
            (levels, "levels"),
            (features, "features_per_level"),
            (log2_table_size, "log2_table_size"),
            (base_resolution, "base_resolution"),
        ):
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name}: expected a positive int, got {value!r}")
        if log2_table_size > 30:
            raise ValueError(f"log2_table_size: expected <= 30 (int32 row indices), got {log2_table_size}")
        if not isinstance(max_resolution, int) or max_resolution < base_resolution:
            raise ValueError(
                f"max_resolution: expected an int >= base_resolution={base_resolution}, got {max_resolution!r}"
            )
        table_size = 1 << log2_table_size
        growth = math.exp((math.log(max_resolution) - math.log(base_resolution)) / (levels - 1)) if levels > 1 else 1.0
        resolutions, offsets, sizes, dense = [], [], [], []
        offset = 0
        for level in range(levels):
            # The epsilon keeps exact powers (e.g. 16 * 2^l) from flooring one below.
            resolution = max(1, int(math.floor(base_resolution * growth**level + 1e-6)))
            vertices = (resolution + 1) ** 3
            is_dense = vertices <= table_size
            size = vertices if is_dense else table_size
            resolutions.append(resolution)
            offsets.append(offset)
            sizes.append(size)
            dense.append(is_dense)
            offset += size
        if offset >= 2**31:
            raise ValueError(f"hash grid: {offset} table rows exceed int32 indexing; lower levels or log2_table_size")
        return cls(tuple(resolutions), tuple(offsets), tuple(sizes), tuple(dense), features)

    @property
    def levels(self) -> int:
        return len(self.resolutions)

    @property
    def rows(self) -> int:
        """E, total table rows."""
        return self.offsets[-1] + self.sizes[-1]

    @property
    def output_dim(self) -> int:
        """L * F, width of the encoding."""
        return self.levels * self.features


_STRUCTS: dict[tuple[HashGridLayout, str], hashgrid_kernels.HashGrid] = {}


def _grid_struct(layout: HashGridLayout, device: str) -> hashgrid_kernels.HashGrid:
    """The kernels' HashGrid struct for `layout` on `device` (built once, cached)."""
    key = (layout, device)
    if key not in _STRUCTS:
        grid = hashgrid_kernels.HashGrid()
        grid.resolution = wp.array(layout.resolutions, dtype=wp.int32, device=device)
        grid.offset = wp.array(layout.offsets, dtype=wp.int32, device=device)
        grid.size = wp.array(layout.sizes, dtype=wp.int32, device=device)
        grid.dense = wp.array([int(d) for d in layout.dense], dtype=wp.int32, device=device)
        grid.features = layout.features
        _STRUCTS[key] = grid
    return _STRUCTS[key]


def _stream(device: str):
    """Warp stream wrapping torch's current CUDA stream (so the two never race); None on CPU."""
    if device.startswith("cuda"):
        return wp.stream_from_torch(torch.cuda.current_stream(torch.device(device)))
    return None


def _launch(kernel, dim, inputs, outputs, device: str) -> None:
    stream = _stream(device)
    if stream is None:
        wp.launch(kernel, dim=dim, inputs=inputs, outputs=outputs, device=device)
    else:
        wp.launch(kernel, dim=dim, inputs=inputs, outputs=outputs, device=device, stream=stream)


class _EncodeHashGrid(torch.autograd.Function):
    """Warp forward / backward of the encoding; see `encode_hashgrid`."""

    @staticmethod
    def forward(ctx, positions: torch.Tensor, table: torch.Tensor, layout: HashGridLayout) -> torch.Tensor:
        device = str(positions.device)
        device = "cuda:0" if device == "cuda" else device
        positions = positions.detach().contiguous()
        table_data = table.detach().contiguous()
        count = positions.shape[0]
        encoded = torch.empty(count, layout.output_dim, device=positions.device, dtype=torch.float32)
        if count:
            grid = _grid_struct(layout, device)
            _launch(
                hashgrid_kernels.encode_hashgrid,
                dim=(count, layout.levels),
                inputs=[grid, wp.from_torch(positions, dtype=wp.vec3), wp.from_torch(table_data)],
                outputs=[wp.from_torch(encoded)],
                device=device,
            )
        ctx.layout = layout
        ctx.device = device
        ctx.save_for_backward(positions, table_data)
        return encoded

    @staticmethod
    def backward(ctx, v_encoded: torch.Tensor):
        positions, table = ctx.saved_tensors
        layout, device = ctx.layout, ctx.device
        v_encoded = v_encoded.contiguous().to(torch.float32)
        count = positions.shape[0]
        grid = _grid_struct(layout, device) if count else None
        v_positions = v_table = None
        wp_positions = wp.from_torch(positions, dtype=wp.vec3) if count else None
        if ctx.needs_input_grad[1]:
            v_table = torch.zeros_like(table)
            if count:
                _launch(
                    hashgrid_kernels.accumulate_hashgrid_table_grad,
                    dim=(count, layout.levels),
                    inputs=[grid, wp_positions, wp.from_torch(v_encoded)],
                    outputs=[wp.from_torch(v_table)],
                    device=device,
                )
        if ctx.needs_input_grad[0]:
            v_positions = torch.zeros_like(positions)
            if count:
                _launch(
                    hashgrid_kernels.accumulate_hashgrid_position_grad,
                    dim=(count, layout.levels),
                    inputs=[grid, wp_positions, wp.from_torch(table), wp.from_torch(v_encoded)],
                    outputs=[wp.from_torch(v_positions, dtype=wp.vec3)],
                    device=device,
                )
        return v_positions, v_table, None


def encode_hashgrid(positions: torch.Tensor, table: torch.Tensor, layout: HashGridLayout) -> torch.Tensor:
    """Hash-grid encoding of points in the unit cube (Warp kernels, differentiable).

    Args:
        positions: [N, 3] float32 in [0, 1]^3 (clamped outside).
        table: [E, F] float32, E = layout.rows, F = layout.features.
        layout: the grid's `HashGridLayout`.

    Returns:
        [N, L * F] float32 encoding; gradients flow to `table` (atomic scatter) and `positions`.
    """
    _check_inputs(positions, table, layout)
    return _EncodeHashGrid.apply(positions, table, layout)


def encode_hashgrid_torch(positions: torch.Tensor, table: torch.Tensor, layout: HashGridLayout) -> torch.Tensor:
    """Pure-torch twin of `encode_hashgrid` (same layout, same numbers, torch autograd).

    Args / Returns: as `encode_hashgrid`.
    """
    _check_inputs(positions, table, layout)
    # int64 arithmetic with an explicit 2^32 wrap reproduces the kernels' uint32 hashing.
    mask32 = (1 << 32) - 1
    corners = torch.tensor(
        [[c & 1, (c >> 1) & 1, (c >> 2) & 1] for c in range(8)], device=positions.device, dtype=torch.int64
    )  # [8, 3]
    inside = (positions >= 0.0) & (positions <= 1.0)
    clamped = positions.clamp(0.0, 1.0)
    # Route the gradient as the kernel does: zero along axes that were clamped.
    clamped = torch.where(inside, positions, clamped.detach())
    outputs = []
    for level in range(layout.levels):
        resolution = layout.resolutions[level]
        scaled = clamped * resolution
        origin = torch.floor(scaled.detach()).clamp(max=float(resolution - 1))
        frac = scaled - origin  # [N, 3]
        vertex = origin.to(torch.int64)[:, None, :] + corners[None]  # [N, 8, 3]
        if layout.dense[level]:
            stride = resolution + 1
            rows = vertex[..., 0] + stride * (vertex[..., 1] + stride * vertex[..., 2])
        else:
            hx = vertex[..., 0] & mask32
            hy = (vertex[..., 1] * _PRIME_Y) & mask32
            hz = (vertex[..., 2] * _PRIME_Z) & mask32
            rows = (hx ^ hy ^ hz) % layout.sizes[level]
        rows = rows + layout.offsets[level]
        axis_weights = torch.where(corners[None].bool(), frac[:, None, :], 1.0 - frac[:, None, :])  # [N, 8, 3]
        weights = axis_weights.prod(dim=-1)  # [N, 8]
        outputs.append((weights[..., None] * table[rows]).sum(dim=1))  # [N, F]
    if not outputs:
        return positions.new_zeros(positions.shape[0], 0)
    return torch.cat(outputs, dim=1)


def _check_inputs(positions: torch.Tensor, table: torch.Tensor, layout: HashGridLayout) -> None:
    check_shape(positions, "positions", (None, 3))
    check_shape(table, "table", (layout.rows, layout.features))
    if positions.dtype != torch.float32 or table.dtype != torch.float32:
        raise ValueError(f"positions, table: expected float32, got {positions.dtype} and {table.dtype}")
    if positions.device != table.device:
        raise ValueError(f"positions, table: expected one device, got {positions.device} and {table.device}")


class HashGridEncoding(torch.nn.Module):
    """The learnable table plus its layout; `forward(positions [N, 3] unit cube) -> [N, L * F]`.

    Args:
        layout: the grid's `HashGridLayout`.
        device: where the table lives (default vista.device.default()).
        seed: seeds the table's initialisation.
        backend: "warp" (vista_kernels/hashgrid.py) or "torch" (the twin; slow, for checks).
        init_scale: table entries start uniform in [-init_scale, init_scale].
    """

    BACKENDS = ("warp", "torch")

    def __init__(
        self,
        layout: HashGridLayout,
        *,
        device: str | None = None,
        seed: int = 0,
        backend: str = "warp",
        init_scale: float = 1e-4,
    ):
        super().__init__()
        if backend not in self.BACKENDS:
            raise ValueError(f"backend: expected one of {list(self.BACKENDS)}, got {backend!r}")
        check_positive(init_scale, "init_scale")
        self.layout = layout
        self.backend = backend
        self.device = vista_device.resolve(device)
        generator = torch.Generator().manual_seed(int(seed))
        init = (torch.rand(layout.rows, layout.features, generator=generator) * 2.0 - 1.0) * init_scale
        self.table = torch.nn.Parameter(init.to(self.device))

    @property
    def output_dim(self) -> int:
        return self.layout.output_dim

    def forward(self, positions: torch.Tensor) -> torch.Tensor:
        if self.backend == "warp":
            return encode_hashgrid(positions, self.table, self.layout)
        return encode_hashgrid_torch(positions, self.table, self.layout)
