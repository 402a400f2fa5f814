#!/usr/bin/env bash
# User path: human-pseudo-robot (HPP) pairs -> the stage-1 pair dataset that `lidea-distill --stage=1` trains
# on (docs/converters.md).
#   HPP_SRC=DIR: convert your own HPP folder (hpp.json, sequences/<id>/{human,pseudo_robot,robot_mask}/,
#                annotations.npz; the layout is in lerobot_lidea/convert/hpp_layout.py);
#   otherwise:   make one first from simulated human demonstrations (`lidea-sim-demos --embodiment=human`),
#                through `lidea-synthesize-pseudo --stage=1`: the virtual gripper fitted to the hand, the arm
#                solved by IK and rendered in the hand's place, the hand inpainted.
# Then `lidea-convert hpp` writes the LeRobotDataset and `lidea-validate-dataset` checks it.
#
# Usage (repository root):  bash examples/convert_hpp_pairs.sh [OUT]     (default OUT: outputs/hpp_pairs)
# Sizes: default 10 human episodes at 640x480, pairs at 512x288, a few minutes of CPU (estimate, not timed);
# TINY=1: 1 episode of 6 frames at 64x48: 69 s of CPU (measured, mostly the 4 commands' start-up), so about
# a minute on an idle 2-core machine.
# A rerun in the same OUT skips the finished steps.
source "$(dirname "$0")/_lib.sh"
claim_output convert_hpp_pairs "${1:-outputs/hpp_pairs}"

if [ "$TINY" = 1 ]; then
  DEMOS="--num_episodes=1 --image_width=64 --image_height=48 --episode_length=6 --keep_failed=true"
  PAIRS_SIZE="--image_width=64 --image_height=48 --min_frames=1"
else
  DEMOS="--num_episodes=10 --image_width=640 --image_height=480"
  PAIRS_SIZE="--image_width=512 --image_height=288"
fi

# 1. An HPP folder: yours, or one synthesised from simulated human demonstrations.
if [ -n "${HPP_SRC:-}" ]; then
  HPP=$HPP_SRC
else
  HPP=$OUT/hpp
  step "$OUT/human/meta/info.json" "$OUT/human" lidea-sim-demos --task=stack --embodiment=human $DEMOS \
    --repo_id=local/hpp_human --root="$OUT/human"
  # --placement.mode=dataset: the robot base where the demonstration's camera extrinsics put it (a video
  # without extrinsics uses the default `auto`, which places the base from the hand's approach direction).
  step "$HPP/hpp.json" "$HPP" lidea-synthesize-pseudo --stage=1 --src="$OUT/human" --src_repo_id=local/hpp_human \
    --root="$HPP" --placement.mode=dataset
fi

# 2. HPP folder -> LeRobotDataset of (observation.images.human, observation.images.pseudo_robot) pairs.
step "$OUT/pairs/meta/info.json" "$OUT/pairs" lidea-convert hpp --src="$HPP" --repo_id=local/hpp_pairs \
  --root="$OUT/pairs" $PAIRS_SIZE
lidea-validate-dataset --repo_id=local/hpp_pairs --root="$OUT/pairs"
echo "pairs: $OUT/pairs (train on them: lidea-distill --stage=1 --pairs.repo_id=local/hpp_pairs --pairs.root=$OUT/pairs ...)"
