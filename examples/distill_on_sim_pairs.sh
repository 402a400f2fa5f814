#!/usr/bin/env bash
# User path: distil the encoders on simulator pairs and publish one (docs/distillation.md):
#   stage 1: teacher E_H = a tiny random DINOv3, student E_P, on (human, pseudo-robot) pairs;
#   stage 2: teacher E_P (the stage-1 student), student E_R, on (pseudo-robot, robot) pairs;
#   transitive check: E_H on human frames against E_H / E_P / E_R on the real-like robot frames of the same
#   held-out states (stage-1 triplets);
#   publish: `lidea-push-encoder` writes E_R's model card with its alignment metrics; DRY_RUN=false (with
#   REPO_ID=you/name, HF_HUB_OFFLINE=0 and a Hub token) uploads it, the default only prints what it would push.
# Each stage trains on its pairs and is reported (`lidea-align-report`) on held-out pairs (other seeds):
# "before" = the stage's teacher on both domains, "after" = the distilled student.
#
# Usage (repository root):  bash examples/distill_on_sim_pairs.sh [OUT]     (default OUT: outputs/distill_sim)
# Sizes: default 512 training and 64 held-out frames per stage at 64x64, 1500 steps (configs/distill_tiny.yaml):
# 12 min 9 s on CPU from scratch (2 cores; measured before the push step, which takes seconds); TINY=1: 4
# frames at 64x48, 2 steps, each repeated command once (see below): 10 commands, about 3 min of CPU
# (estimated at ~16 s of start-up each, the cost measured for the other examples' commands).
# A rerun in the same OUT skips the steps whose output is complete and resumes an interrupted distillation.
source "$(dirname "$0")/_lib.sh"
claim_output distill_on_sim_pairs "${1:-outputs/distill_sim}"

if [ "$TINY" = 1 ]; then
  PAIRS="--image_width=64 --image_height=48 --frames_per_sequence=4 --num_workers=1"
  TRAIN_FRAMES=4 HELDOUT_FRAMES=4 DISTILL_SIZE="--steps=2 --batch_size=2 --save_freq=2"
  # Every command line below runs, but each repeated one only once: the "after" reports on the training
  # pairs, no "before" baselines, the transitive check of E_R alone (its numbers mean nothing at this size).
  HELDOUT=pairs_train RUNS="after" TRANSITIVE="E_R"
else
  PAIRS="--image_width=64 --image_height=64 --frames_per_sequence=8 --num_workers=2"
  TRAIN_FRAMES=512 HELDOUT_FRAMES=64 DISTILL_SIZE=""
  HELDOUT=pairs_heldout RUNS="before after" TRANSITIVE="E_H E_P E_R"
fi
PAIRS="--task=stack --use_videos=false $PAIRS"

step "$OUT/tiny_dinov3/config.json" "$OUT/tiny_dinov3" python -m lerobot_lidea.distill.encoders "$OUT/tiny_dinov3"

run_stage() {  # run_stage STAGE TEACHER
  local stage=$1 teacher=$2 dir=$OUT/stage$1
  step "$dir/pairs_train/meta/info.json" "$dir/pairs_train" lidea-sim-pairs --stage="$stage" $PAIRS \
    --num_frames=$TRAIN_FRAMES --seed=0 --repo_id=local/sim_pairs"$stage" --root="$dir/pairs_train"
  [ "$HELDOUT" = pairs_train ] || step "$dir/pairs_heldout/meta/info.json" "$dir/pairs_heldout" lidea-sim-pairs \
    --stage="$stage" $PAIRS --num_frames=$HELDOUT_FRAMES --seed=1000 --repo_id=local/sim_pairs"$stage"_heldout \
    --root="$dir/pairs_heldout"
  if [ ! -f "$dir/distill/encoder/distillation.json" ]; then
    local resume=false  # resume from the last checkpoint of an interrupted run, else start over
    if [ -e "$dir/distill/checkpoints/last" ]; then resume=true; else rm -rf "$dir/distill"; fi
    lidea-distill --config_path="$CONFIGS/distill_tiny.yaml" --stage="$stage" --teacher="$teacher" $DISTILL_SIZE \
      --pairs.repo_id=local/sim_pairs"$stage" --pairs.root="$dir/pairs_train" --output_dir="$dir/distill" \
      --resume=$resume
  fi
  local -A students=([before]=$teacher [after]=$dir/distill/encoder)
  local heldout_repo=local/sim_pairs$stage
  [ "$HELDOUT" = pairs_train ] || heldout_repo=${heldout_repo}_heldout
  for run in $RUNS; do
    step "$dir/align_$run/align_report.json" "$dir/align_$run" lidea-align-report --teacher="$teacher" \
      --student="${students[$run]}" --pairs.repo_id=$heldout_repo --pairs.root="$dir/$HELDOUT" \
      --output_dir="$dir/align_$run"
  done
}

run_stage 1 "$OUT/tiny_dinov3"
run_stage 2 "$OUT/stage1/distill/encoder"

TRIPLETS=$OUT/transitive/triplets_heldout
step "$TRIPLETS/meta/info.json" "$TRIPLETS" lidea-sim-pairs --stage=1 --real_like_robot=true $PAIRS \
  --num_frames=$HELDOUT_FRAMES --seed=1000 --repo_id=local/sim_triplets_heldout --root="$TRIPLETS"
declare -A ENCODERS=([E_H]=$OUT/tiny_dinov3 [E_P]=$OUT/stage1/distill/encoder [E_R]=$OUT/stage2/distill/encoder)
for encoder in $TRANSITIVE; do
  step "$OUT/transitive/align_$encoder/align_report.json" "$OUT/transitive/align_$encoder" lidea-align-report \
    --teacher="$OUT/tiny_dinov3" --student="${ENCODERS[$encoder]}" --student_image_key=observation.images.robot \
    --pairs.repo_id=local/sim_triplets_heldout --pairs.root="$TRIPLETS" --output_dir="$OUT/transitive/align_$encoder"
done

python - "$OUT" "$RUNS" "$TRANSITIVE" <<'PY'
import json, sys
out, runs, encoders = sys.argv[1], sys.argv[2].split(), sys.argv[3].split()
reports = [(f"stage {s} {run}", f"stage{s}/align_{run}") for s in (1, 2) for run in runs]
reports += [(f"human vs robot, robot frames by {e}", f"transitive/align_{e}") for e in encoders]
for name, folder in reports:
    summary = json.load(open(f"{out}/{folder}/align_report.json"))["summary"]
    print(f"{name}:", {key: round(value, 4) for key, value in summary.items() if value is not None})
PY

# Publish E_R (the robot frames' encoder) with a model card carrying its stage-2 alignment.
REPO_ID=${REPO_ID:-your-name/lidea-e_r-sim} DRY_RUN=${DRY_RUN:-true}
lidea-push-encoder "$OUT/stage2/distill" --repo_id="$REPO_ID" \
  --align_report="$OUT/stage2/align_after/align_report.json" --dry_run="$DRY_RUN"
if [ "$DRY_RUN" = true ]; then
  echo "dry run: would push $OUT/stage2/distill/encoder to $REPO_ID:" $(ls "$OUT/stage2/distill/encoder")
fi
