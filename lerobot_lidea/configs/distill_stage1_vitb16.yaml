# Paper-scale stage 1 (human -> pseudo-robot, HPP-style pairs) on DINOv3 ViT-B/16.
# Multi-GPU: accelerate launch --multi_gpu --num_processes=8 -m lerobot_lidea.distill.cli_distill \
#   --config_path=configs/distill_stage1_vitb16.yaml --pairs.repo_id=... --pairs.root=... --output_dir=...
stage: 1
teacher: facebook/dinov3-vitb16-pretrain-lvd1689m
steps: 20000
batch_size: 64          # pairs per GPU; 8 GPUs -> 512 pairs per step
lr: 2.0e-5
head_mode: warmup
head:
  n_prototypes: 65536
  ibot_n_prototypes: 65536
  bottleneck_dim: 256
  hidden_dim: 2048
  n_layers: 3
  warmup_steps: 2000
  teacher_momentum: 0.994
crops:
  teacher_size: [224, 400]   # full 16:9 frame, 14 x 25 patches
  global_size: 224
  local_size: 96
  n_global: 2
  n_local: 8
  roi_prob: 0.5
optim:
  head_lr: 1.0e-3
  lr_warmup_steps: 1000
  weight_decay: 0.04
  layer_decay: 0.9
  patch_embed_lr_mult: 0.2
  grad_clip: 3.0
mixed_precision: bf16
num_workers: 8
log_freq: 50
save_freq: 1000
