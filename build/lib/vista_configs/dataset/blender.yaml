# Blender NeRF folder (transforms_{train,test}.json, RGBA PNGs), e.g. NeRF-synthetic lego:
# pool = train split, test views = test split; image size from data.downscale.
kind: blender
path: ../shared/data/lego      # relative to the directory the experiment is launched from
background: [1.0, 1.0, 1.0]    # RGB behind transparent pixels (white: the NeRF-synthetic convention)
