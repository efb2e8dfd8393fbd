"""Warp kernels and @wp.func helpers only: no torch, no orchestration, no I/O.

One module per kernel family; every kernel's docstring states its launch dimension and the
shapes of its inputs and outputs.
"""
