# A capture of a simulated scene written by `python -m experiments.capture out=DIR` (nerfstudio
# layout plus depth, label PNGs and labels.json). hydra.utils.instantiate(cfg.dataset) returns
# the list of PosedFrames (with depth and labels).
_target_: vista.data.load_dataset
path: outputs/capture          # the capture's out=DIR, relative to the launch directory
split: all                     # all | train | test (every 8th frame)
downscale: 1
background: [1.0, 1.0, 1.0]
