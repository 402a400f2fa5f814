# Paper-scale stage 2 (pseudo-robot -> real robot): teacher = the stage-1 student E_P, standard multi-crop,
# no RoInt crops. Small free-move robot recordings suffice.
stage: 2
teacher: outputs/distill_stage1/encoder
steps: 3000
batch_size: 64
lr: 2.0e-5
head_mode: warmup
head:
  n_prototypes: 65536
  ibot_n_prototypes: 65536
  bottleneck_dim: 256
  hidden_dim: 2048
  n_layers: 3
  warmup_steps: 500
  teacher_momentum: 0.994
crops:
  teacher_size: [224, 400]
  global_size: 224
  local_size: 96
  n_global: 2
  n_local: 8
  roi_prob: 0.0
optim:
  head_lr: 1.0e-3
  lr_warmup_steps: 200
  weight_decay: 0.04
  layer_decay: 0.9
  patch_embed_lr_mult: 0.2
  grad_clip: 3.0
mixed_precision: bf16
num_workers: 8
log_freq: 50
save_freq: 500
