"""Procedural indoor scenes, the Warp ray-cast RGB-D renderer and the planar robot model."""
