# LIDEA policy, simulation preset: learns lidea_tabletop tasks from ~50 demos (128x96 renders) on a 2-core CPU.
#   lerobot-train --config_path=configs/lidea_sim.yaml --dataset.repo_id=local/stack50 --dataset.root=<dataset>
#   lerobot-eval --policy.path=<out>/checkpoints/last/pretrained_model --env.type=lidea_tabletop \
#     --env.task=stack --env.observation_width=128 --env.observation_height=96
# The tiny preset's network with the choices measured in docs/policy.md ("What makes it learn", "Third round"
# to "Sixth round"): x0 ("sample") prediction, the action range fitted to the data, no TCP state in the head's
# condition (as RISE-2), 1 cm voxels above the table top, 8 cm tokens located at their
# voxels' centroid with their position codes in the readout's values, and RISE-2-strength translation
# augmentation. Any other flag overrides a value here.
# stack: 21/50 and 13/50 (two trainings) at these 15000 steps with the regressed chunk executed (7/50 sampling
# the diffusion head of the 21/50 network), 9-15/50 with the regression at weight 1 and diffusion sampling,
# 8/50 without the regression (docs/policy.md, "Sixth" to "Eighth round"). Both cores, ~47 min: accelerate launch --multi_gpu
# --num_processes=2 $(which lerobot-train) --config_path=... --batch_size=8 --policy.device=cpu
# (docs/performance.md). close_lid needs only --steps=4000 (50/50).
steps: 15000
batch_size: 16
num_workers: 1
# Image datasets (no video decoding) are fork-safe; forked workers also inherit the plugin's backport of
# LeRobot 0.7's column-pruned action-chunk query (lerobot_lidea/dataset/lerobot_backports.py).
dataloader_multiprocessing_context: fork
seed: 1000
log_freq: 100
save_freq: 5000
wandb:
  enable: false
policy:
  type: lidea
  push_to_hub: false
  chunk_size: 20
  n_action_steps: 10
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
  # The table top (z = 0 in the base frame) is cropped: 93 % of a frame's points were table, and the
  # sparse convolutions' cost grows with the voxel count (docs/policy.md).
  workspace_min: [0.0, -0.7, 0.008]
  voxel_size: 0.01
  # Coloured points: with a random-init ViT the dense features carry no colour, and xyz alone left the
  # policy unable to tell the blue block from the yellow one (docs/policy.md).
  cloud_point_features: xyzrgb
  max_points: 3000
  # A 3 cm gripper sampling: at 1 cm the filled gripper was 581 of a frame's ~676 points.
  gripper_point_spacing: 0.03
  cloud_stem_channels: 16
  cloud_encoder_planes: [16, 16, 32, 32]
  cloud_feature_dim: 32
  aligner_mlp_channels: [64, 64]
  scene_encoder_planes: [64, 64, 64, 64]
  # 8 cm token cells (RISE-2's strides give 32 cm at 1 cm voxels: 7.6 tokens over the task area).
  scene_encoder_strides: [4, 2, 1, 1]
  token_positions: centroid
  readout_value_positions: true
  hidden_dim: 64
  max_num_tokens: 64
  num_heads: 4
  num_layers: 1
  dim_feedforward: 128
  down_dims: [32, 64]
  diffusion_step_embed_dim: 32
  prediction_type: sample
  # With the state in the condition the loss falls without reading the scene: after 9000 steps stack picks
  # 4/50 with it and 18/50 without; close_lid 50/50 either way (docs/policy.md, "Fifth"/"Sixth round").
  state_condition: false
  # An MLP on the condition regresses the chunk beside the diffusion loss, and its chunk is what is executed:
  # on stack 21/50 against 7/50 sampling the same network's diffusion head (paired over the same 50 seeds,
  # McNemar p = 0.004); at weight 1, 16/50 against 9/50 (docs/policy.md, "Seventh"/"Eighth round").
  # --policy.action_inference=diffusion samples the head instead, as RISE-2 (for multimodal demos).
  action_regression_weight: 5.0
  action_inference: regression
  # Not TCP-centred: relative to the TCP, the translation augmentation below is a no-op (docs/policy.md).
  action_range_margin_m: 0.02
  augment_translation_m: 0.2
  augment_rotation_deg: 10.0
  optimizer_lr: 1.0e-3
  scheduler_warmup_steps: 200
