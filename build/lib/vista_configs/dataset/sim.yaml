# The simulator's scenes, generated in-process: the scene comes from the `scene` group, image and
# pool sizes from `data` (width, height, fov_deg, pool_size, test_size, scene_seed, use_depth).
kind: sim
