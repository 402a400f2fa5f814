# lidea-benchmark, full preset: every cell of docs/benchmark.md on the CPU, 50 evaluation episodes each.
#   lidea-benchmark --config_path=configs/benchmark_sim.yaml --output_dir=outputs/benchmark [--cells=robot_10]
# Many hours on a 2-core CPU (10 trainings with the lidea_sim.yaml policy preset, whose own steps, batch
# size and seed are used); run it in the background cell by cell (docs/benchmark.md). On a GPU add
# --policy.device=cuda (and a paper-scale policy preset, e.g. --policy.preset=configs/lidea_paper.yaml).
eval_seed: 100000  # episode i of every cell: seed 100000 + i, disjoint from every demo and pair seed below
eval_episodes: 50
data:
  task: stack
  robot_demos_few: 10  # robot_10, lidea_10r_40h and the ablations
  robot_demos_all: 50  # robot_50
  human_demos: 40
  image_width: 128
  image_height: 96
  robot_seed: 0
  human_seed: 10000
  ood_human_seed: 20000
  num_workers: 1
encoders:
  teacher: null  # E_H: null = the policy preset's seeded random-init DINOv3, written to encoders/teacher
  stage1: null
  stage2: null
  stage1_preset: configs/distill_tiny.yaml  # its own steps (1500) and batch size (16)
  stage2_preset: configs/distill_tiny.yaml
  seed: 1000
  pairs_frames: 512
  frames_per_sequence: 8
  pairs_width: 64
  pairs_height: 64
  stage1_seed: 30000
  stage2_seed: 40000
policy:
  preset: configs/lidea_sim.yaml
  device: cpu
  human_sampling_ratio: 0.5
eval:
  batch_size: 1
