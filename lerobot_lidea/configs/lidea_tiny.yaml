# LIDEA policy, tiny CPU preset: trains in minutes on a laptop CPU (random-init tiny DINOv3, small encoders).
#   lerobot-train --config_path=configs/lidea_tiny.yaml --dataset.repo_id=local/demos --dataset.root=<dataset>
# Any other flag overrides a value here (e.g. --steps=200 --policy.device=cuda).
steps: 1000
batch_size: 8
num_workers: 0
seed: 1000
log_freq: 50
save_freq: 500
wandb:
  enable: false
policy:
  type: lidea
  push_to_hub: false
  chunk_size: 20
  n_action_steps: 10
  # Dense 2D encoder: a seeded random DINOv3 (4 registers, patch 16) on 96x160 images -> 6x10 patch grid.
  vision_backbone: random-init
  random_vision_config:
    hidden_size: 48
    num_hidden_layers: 2
    num_attention_heads: 2
    intermediate_size: 96
    num_register_tokens: 4
    patch_size: 16
  image_size: [96, 160]
  image_feature_dim: 32
  # Hybrid cloud: 1 cm voxels, at most 3000 points per frame.
  voxel_size: 0.01
  max_points: 3000
  # Sparse encoders, transformer and U-Net, all small.
  cloud_stem_channels: 16
  cloud_encoder_planes: [16, 16, 32, 32]
  cloud_feature_dim: 32
  aligner_mlp_channels: [64, 64]
  scene_encoder_planes: [64, 64, 64, 64]
  hidden_dim: 64
  max_num_tokens: 64
  num_heads: 4
  num_layers: 1
  dim_feedforward: 128
  down_dims: [32, 64]
  diffusion_step_embed_dim: 32
  optimizer_lr: 1.0e-3
  scheduler_warmup_steps: 50
