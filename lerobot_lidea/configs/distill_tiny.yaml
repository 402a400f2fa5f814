# CPU smoke preset (minutes): a tiny random DINOv3 teacher on 64x64 pairs, head-free feature distillation.
# Make the teacher first:  python -m lerobot_lidea.distill.encoders outputs/tiny_dinov3
# Reproduce the documented simulator evidence end to end:  bash examples/distill_on_sim_pairs.sh
# A random teacher has none of DINOv3's invariances: the CLS of a 0.9-1 scale crop differs from the full
# frame's more (cosine 0.972) than a human frame's from its paired pseudo-robot frame (0.994), a local crop's
# far more (0.935). So this preset departs from the paper-scale ones (docs/distillation.md, "Tiny preset"):
# head_mode=feature, global crops = the full frame (pixel-aligned with the teacher), no local crops, no
# photometric augmentation, KoLeo off, CLS term weighted 3x (its cosine distances are ~30x smaller than the
# patches').
stage: 1
teacher: outputs/tiny_dinov3
steps: 1500
batch_size: 16
lr: 1.0e-3
head_mode: feature
head:  # used with --head_mode=warmup
  n_prototypes: 256
  ibot_n_prototypes: 256
  bottleneck_dim: 32
  hidden_dim: 128
  n_layers: 3
  warmup_steps: 50
  teacher_momentum: 0.99
crops:
  teacher_size: [64, 64]
  global_size: 64
  global_scale: [1.0, 1.0]
  local_size: 32
  local_scale: [0.1, 0.4]
  n_global: 2
  n_local: 0  # --crops.n_local=4 turns RoInt crops on (roi_prob of them), see docs
  roi_prob: 0.5
  color_jitter_prob: 0.0
  grayscale_prob: 0.0
  blur_prob: [0.0, 0.0, 0.0]
  solarize_prob: 0.0
loss:
  dino_weight: 3.0
  koleo_weight: 0.0
optim:
  head_lr: 1.0e-3
  lr_warmup_steps: 20
  layer_decay: 0.9
num_workers: 0
log_freq: 50
save_freq: 500
mixed_precision: fp32
