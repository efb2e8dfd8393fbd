# Semantic field f: R^3 -> R^l (hash grid + MLP) trained jointly with the splat, and relevance
# (vista.semantic.field, vista.semantic.relevance). l comes from the encoder (configs/encoder).
field:                  # vista.semantic.field.FieldConfig
  levels: 16            # L hash-grid levels
  features_per_level: 2 # F
  log2_table_size: 19   # T = 2^19 rows per hashed level
  base_resolution: 16   # N_min cells per axis (coarsest level)
  max_resolution: 1024  # N_max cells per axis (finest level), over the field's bounds
  hidden_dim: 64        # MLP width
  hidden_layers: 2      # ReLU hidden layers
  backend: warp         # warp (vista_kernels/hashgrid.py) | torch (twin, for checks)
trainer:                # vista.semantic.field.TrainerConfig
  rays_per_frame: 4096  # pixels lifted with the rendered depth per frame per splat step
  iterations: 1         # field Adam steps per splat step
  grid_lr: 1.0e-2       # hash table learning rate (Instant-NGP)
  mlp_lr: 3.0e-3        # MLP learning rate
  mse_weight: 1.0       # per-point squared L2 distance
  cosine_weight: 1.0    # 1 - cosine similarity
  feature_cache: 256    # frames whose encoder features stay cached (7.4 MB each at 640x480, patch 8)
  embed_chunk: 262144   # points per chunk when embedding the splat's means
bounds_margin: 0.5      # metres added around the scene bounds for the field's box
relevance:              # vista.semantic.relevance
  mode: lerf            # lerf (pairwise softmax vs negatives, min) | cosine
  temperature: 10.0     # LERF: softmax over 10 * cosine
  negatives: [object, things, stuff, texture]
