# The offline encoder pair of configs/encoder/label-text.yaml with 4-pixel patches: a 16 x 12
# feature grid on the CPU default's 64 x 48 images (CLIP ViT-B/16 gives 14 x 14 on 224 px; 8-pixel
# patches leave an 8 x 6 grid in which a 1 m object rarely fills a patch, and the semantic field
# then barely separates it from the walls: docs/explore.md).
defaults:
  - /encoder/label-text@_here_
  - _self_
patch_size: 4
object_weight: 3.0       # object pixels weigh 3 structural ones: CLIP patches are object-centric (docs/explore.md)
