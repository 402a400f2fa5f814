# LIDEA policy, paper-scale preset: RISE-2 sizes with DINOv3 ViT-B/16 at 288x512 (18x32 patch grid), 5 mm voxels,
# ResNet14Mini/ResNet14Max, 4-layer readout transformer (d=512), ConditionalUnet1D (256, 512) + DDIM 20 steps.
#   lerobot-train --config_path=configs/lidea_paper.yaml --dataset.repo_id=<merged> --dataset.root=<dir> \
#     --policy.human_encoder=<E_H folder> --policy.robot_encoder=<E_R folder> --policy.human_sampling_ratio=0.5
# RISE-2 trains 60k steps at global batch 240 on 4 GPUs (60 per GPU): use `accelerate launch lerobot-train ...`.
steps: 60000
batch_size: 60
num_workers: 8
seed: 233
log_freq: 100
save_freq: 2500
wandb:
  enable: false
policy:
  type: lidea
  push_to_hub: false
  chunk_size: 20
  # RISE-2's fixed action range (base frame, m; RISE2_ACTION_XYZ_MIN/MAX): the workspace + 0.2 m / 30 deg.
  action_xyz_min: [-0.3, -1.0, -0.35]
  action_xyz_max: [1.5, 1.0, 1.2]
  n_action_steps: 20
  vision_backbone: facebook/dinov3-vitb16-pretrain-lvd1689m
  image_size: [288, 512]
  image_feature_dim: 128
  voxel_size: 0.005
  max_points: 40000
  cloud_stem_channels: 32
  cloud_encoder_planes: [32, 64, 128, 128]
  cloud_feature_dim: 128
  aligner_mlp_channels: [256, 256]
  scene_encoder_planes: [256, 256, 512, 512]
  hidden_dim: 512
  max_num_tokens: 150
  num_heads: 8
  num_layers: 4
  dim_feedforward: 2048
  dropout: 0.1
  down_dims: [256, 512]
  diffusion_step_embed_dim: 256
  num_train_timesteps: 100
  num_inference_steps: 20
  optimizer_lr: 3.0e-4
  optimizer_weight_decay: 1.0e-6
  scheduler_warmup_steps: 2000
