# Blender NeRF folder (transforms_{train,val,test}.json, RGBA PNGs), e.g. NeRF-synthetic lego.
# hydra.utils.instantiate(cfg.dataset) returns the list of PosedFrames.
_target_: vista.data.load_dataset
path: ../shared/data/lego      # relative to the directory the experiment is launched from
split: train                   # train | val | test | all
downscale: 1                   # integer area downscaling; intrinsics scale with it
background: [1.0, 1.0, 1.0]    # RGB behind transparent pixels (white: the NeRF-synthetic convention)
