#!/usr/bin/env bash
# User path: record demonstrations on the Flexiv Rizon 4 + 2F-85 + D415 with LeRobot's `lerobot-record`, then
# convert the recording to the LIDEA data contract (docs/flexiv.md). It runs on the simulated arm
# (`--robot.backend=sim`: the MuJoCo tabletop, the simulated D415 as camera `front`) with the scripted
# `flexiv_waypoints` operator, so it needs no hardware; on the real arm use `--robot.backend=real
# --robot.robot_serial=...` with a RealSense camera and a teleoperator (flexiv_keyboard / flexiv_spacemouse).
#   1. lerobot-record: a LeRobotDataset v3 in the robot's raw layout (state, TCP action, RGB, depth in mm);
#   2. lidea-convert robot: TCP [x, y, z, r6, width] in the base frame, joints, RGB, depth, K, T_base_cam;
#   3. lidea-validate-dataset.
#
# Usage (repository root):  bash examples/record_flexiv_sim_and_convert.sh [OUT]   (default OUT: outputs/flexiv_sim)
# Sizes: default 5 episodes of 10 s at 640x480, recorded in real time (about 1 min) plus conversion (estimate,
# not timed); TINY=1: 1 episode of 1 s at 64x48: 54 s of CPU (measured, mostly the 3 commands' start-up), so
# about a minute on an idle 2-core machine.
# A rerun in the same OUT skips the finished steps.
source "$(dirname "$0")/_lib.sh"
claim_output record_flexiv_sim_and_convert "${1:-outputs/flexiv_sim}"

if [ "$TINY" = 1 ]; then
  EPISODES=1 SECONDS_PER_EPISODE=1 WIDTH=64 HEIGHT=48
else
  EPISODES=5 SECONDS_PER_EPISODE=10 WIDTH=640 HEIGHT=480
fi

# 1. Record. Calibration files go under OUT too (the default is LeRobot's home folder).
step "$OUT/raw/meta/info.json" "$OUT/raw" lerobot-record \
  --robot.type=flexiv_rizon4 --robot.backend=sim \
  --robot.cameras="{front: {type: lidea_sim_d415, width: $WIDTH, height: $HEIGHT, fps: 10}}" \
  --robot.calibration_dir="$OUT/calibration" \
  --teleop.type=flexiv_waypoints --teleop.calibration_dir="$OUT/calibration" \
  --dataset.repo_id=local/flexiv_sim_raw --dataset.root="$OUT/raw" --dataset.fps=10 \
  --dataset.single_task="pick up the block" --dataset.num_episodes=$EPISODES \
  --dataset.episode_time_s=$SECONDS_PER_EPISODE --dataset.reset_time_s=0 \
  --dataset.video=false --dataset.push_to_hub=false --play_sounds=false

# 2. Convert to the data contract (the same command converts a recording of the real arm).
step "$OUT/contract/meta/info.json" "$OUT/contract" lidea-convert robot --src="$OUT/raw" \
  --src_repo_id=local/flexiv_sim_raw --repo_id=local/flexiv_sim --root="$OUT/contract" \
  --image_width=$WIDTH --image_height=$HEIGHT --min_frames=1

# 3. Check it against the contract; it can now be trained on like any other LIDEA dataset.
lidea-validate-dataset --repo_id=local/flexiv_sim --root="$OUT/contract"
echo "contract dataset: $OUT/contract (lerobot-train --policy.type=lidea --dataset.repo_id=local/flexiv_sim --dataset.root=$OUT/contract)"
