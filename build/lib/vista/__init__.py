"""VISTA: task-relevant robot exploration with online semantic Gaussian splatting, on Warp.

Stages, in the order data moves: ``vista.sim`` (procedural scenes, ray-cast renderer, robot),
``vista.data`` (posed frames), ``vista.splat`` (Gaussian map), ``vista.semantic`` (encoders,
semantic field, relevance), ``vista.map`` (VoxelMap), ``vista.score`` (gains, baselines),
``vista.plan`` (planners), ``vista.robot``, ``vista.viz``, ``vista.metrics``.
"""

__version__ = "0.1.0"
