# Gaussian splat training (vista.splat). Every parameter and its default is a field of
#   train     -> vista.splat.trainer.TrainConfig (offline Trainer; Inria 3DGS defaults)
#   streaming -> vista.splat.streaming.StreamingConfig (online StreamingTrainer; its `train`
#                defaults to the online schedule, vista.splat.streaming.online_train_config)
# This file starts from them; studies and presets change what they need (splat.train.sh_degree=1).
# Build with vista.config.to_config(TrainConfig, cfg.train) / to_config(StreamingConfig, cfg.streaming).
defaults:
  - /schema/train@train
  - /schema/streaming@streaming
  - _self_
