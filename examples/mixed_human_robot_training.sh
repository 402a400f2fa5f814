#!/usr/bin/env bash
# User path: train a LIDEA policy on mixed human + robot demonstrations and roll it out in simulation, step by
# step (the README's `make demo` runs a smaller version with a report):
#   1. demonstrations of both embodiments in the MuJoCo tabletop (`lidea-sim-demos`; the same later commands
#      accept converted real data: examples/record_flexiv_sim_and_convert.sh, `lidea-convert`);
#   2. one merged dataset (LeRobot's `lerobot-edit-dataset --operation.type=merge`), validated;
#   3. `lerobot-train --policy.type=lidea` (configs/lidea_tiny.yaml; configs/lidea_paper.yaml on a GPU) with
#      half of the loss on human samples;
#   4. `lerobot-eval --env.type=lidea_tabletop`: success in simulation, written to OUT/eval/eval_info.json.
#
# Usage (repository root):  bash examples/mixed_human_robot_training.sh [OUT]   (default OUT: outputs/example)
# Sizes: default 20 robot + 72 human episodes at 640x480, 1000 training steps, 20 evaluation episodes: about
# an hour on 2 CPU cores (estimated from `make demo`'s timings, not timed); TINY=1: 1 + 1 episodes of 6 frames
# at 64x48, 2 steps, 1 evaluation episode of 5 steps: 6 commands, about 2 min of CPU (estimated at ~16 s of
# start-up each, the cost measured for the other examples' commands).
# A rerun in the same OUT skips the finished steps (an interrupted one is redone from scratch).
source "$(dirname "$0")/_lib.sh"
claim_output mixed_human_robot_training "${1:-outputs/example}"

if [ "$TINY" = 1 ]; then
  ROBOT=1 HUMAN=1 WIDTH=64 HEIGHT=48 EVAL_EPISODES=1
  DEMOS="--episode_length=6 --keep_failed=true"
  TRAIN="--steps=2 --batch_size=2 --save_freq=2 --log_freq=1"
  EVAL="--env.episode_length=5"
else
  ROBOT=20 HUMAN=72 WIDTH=640 HEIGHT=480 EVAL_EPISODES=20 DEMOS="" TRAIN="" EVAL=""
fi
SIZE="--image_width=$WIDTH --image_height=$HEIGHT"

# 1. Demonstrations of both embodiments (other seeds for the human ones).
step "$OUT/robot/meta/info.json" "$OUT/robot" lidea-sim-demos --task=stack --embodiment=robot \
  --num_episodes=$ROBOT $SIZE $DEMOS --repo_id=local/stack_robot --root="$OUT/robot"
step "$OUT/human/meta/info.json" "$OUT/human" lidea-sim-demos --task=stack --embodiment=human \
  --num_episodes=$HUMAN $SIZE $DEMOS --repo_id=local/stack_human --root="$OUT/human" --seed=10000

# 2. One dataset for one lerobot-train run, checked against the data contract.
step "$OUT/mixed/meta/info.json" "$OUT/mixed" lerobot-edit-dataset --new_repo_id=local/stack_mixed \
  --new_root="$OUT/mixed" --operation.type=merge --operation.repo_ids="['local/stack_robot', 'local/stack_human']" \
  --operation.roots="['$OUT/robot', '$OUT/human']"
lidea-validate-dataset --repo_id=local/stack_mixed --root="$OUT/mixed"

# 3. Train, with half of the loss on human samples.
step "$OUT/train/checkpoints/last/pretrained_model/config.json" "$OUT/train" lerobot-train \
  --config_path="$CONFIGS/lidea_tiny.yaml" --dataset.repo_id=local/stack_mixed --dataset.root="$OUT/mixed" \
  --policy.human_sampling_ratio=0.5 $TRAIN --output_dir="$OUT/train"

# 4. Roll the policy out in the simulator (for the arm itself: lerobot-rollout --robot.type=flexiv_rizon4).
step "$OUT/eval/eval_info.json" "$OUT/eval" lerobot-eval \
  --policy.path="$OUT/train/checkpoints/last/pretrained_model" --env.type=lidea_tabletop --env.task=stack \
  --env.observation_width=$WIDTH --env.observation_height=$HEIGHT $EVAL --eval.n_episodes=$EVAL_EPISODES \
  --eval.batch_size=1 --output_dir="$OUT/eval"
python -c "import json, sys; o = json.load(open(sys.argv[1]))['overall']; print(f\"success: {o['pc_success']} % of {o['n_episodes']} episodes\")" "$OUT/eval/eval_info.json"
