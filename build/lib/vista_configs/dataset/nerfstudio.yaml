# nerfstudio / instant-ngp folder with transforms.json (OPENCV distortion is undistorted on load),
# e.g. instant-ngp's fox, a COLMAP capture after ns-process-data, or `experiments.capture`'s output.
# pool = train split (train_filenames, else every frame but every 8th), test = the rest.
kind: nerfstudio
path: ../shared/data/fox       # relative to the directory the experiment is launched from
background: [1.0, 1.0, 1.0]    # only used by images with an alpha channel
points: true                   # start the splat from transforms.json's ply_file_path (SfM points) when it names one
