# lidea-benchmark smoke preset (tests/test_benchmark.py): the LIDEA cell end to end (demos of both embodiments,
# merge, E_H, pairs and lidea-distill stages 1 and 2, lerobot-train, lerobot-eval) in about 3 min on a CPU.
# Tiny sizes only check that every command runs; its success rates mean nothing.
cells: lidea_10r_40h
eval_episodes: 1
data:
  robot_demos_few: 1
  robot_demos_all: 2
  human_demos: 1
  image_width: 64
  image_height: 48
encoders:
  stage1_preset: configs/distill_tiny.yaml
  stage2_preset: configs/distill_tiny.yaml
  steps: 2
  batch_size: 2
  pairs_frames: 4
  frames_per_sequence: 4
  pairs_width: 64
  pairs_height: 48
policy:
  preset: configs/lidea_tiny.yaml
  steps: 2
  batch_size: 2
  extra_args: ["--log_freq=1"]
eval:
  episode_length: 5  # control steps
