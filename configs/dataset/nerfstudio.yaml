# nerfstudio / instant-ngp folder with transforms.json (OPENCV distortion is undistorted on load),
# e.g. instant-ngp's fox. hydra.utils.instantiate(cfg.dataset) returns the list of PosedFrames.
_target_: vista.data.load_dataset
path: ../shared/data/fox       # relative to the directory the experiment is launched from
split: train                   # train | test (every 8th frame) | all, or the file's *_filenames lists
downscale: 2                   # 1080x1920 -> 540x960
background: [1.0, 1.0, 1.0]    # only used by images with an alpha channel
