# Stage 0, CPU scale: self-supervised pre-training of a tiny DINOv3 on simulator frames (DINO + iBOT + KoLeo,
# EMA teacher: DINOv3's recipe at tiny scale), so that the sim has an E_H whose features carry scene
# information (a random ViT's CLS barely changes across a sequence, docs/distillation.md).
#   lidea-distill --config_path=configs/distill_pretrain_tiny.yaml --teacher=<random-init tiny DINOv3 folder> \
#       --pairs.repo_id=local/demos --pairs.root=<lidea-sim-demos output> --output_dir=outputs/sim_teacher
# The exported encoder (outputs/sim_teacher/encoder) is the EMA teacher; pass it as the teacher of stage 1.
stage: 0
steps: 2000
batch_size: 32
lr: 5.0e-4
head_mode: warmup
head:
  n_prototypes: 1024
  ibot_n_prototypes: 1024
  bottleneck_dim: 64
  hidden_dim: 256
  n_layers: 3
  warmup_steps: 200  # stage 0: the teacher-temperature warm-up (0.04 -> 0.07)
  teacher_momentum: 0.99  # cosine-increased to 1 over the run
pairs:
  image_key: observation.images.front
crops:
  teacher_size: [64, 64]  # unused in stage 0 (the teacher sees the global crops)
  global_size: 64
  global_scale: [0.35, 1.0]
  local_size: 32
  local_scale: [0.08, 0.35]
  n_global: 2
  n_local: 4
  roi_prob: 0.0
loss:
  koleo_weight: 0.1
  mask_min_patches: 2
optim:
  head_lr: 5.0e-4
  lr_warmup_steps: 100
  layer_decay: 1.0
  patch_embed_lr_mult: 1.0
num_workers: 1
log_freq: 50
save_freq: 500
mixed_precision: fp32
