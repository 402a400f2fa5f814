#!/usr/bin/env bash
# Transitive distillation on simulator pairs, CPU, about 12 minutes on 2 cores (docs/distillation.md):
#   stage 1: teacher E_H = a tiny random DINOv3, student E_P, on (human, pseudo-robot) pairs;
#   stage 2: teacher E_P (the stage-1 student), student E_R, on (pseudo-robot, robot) pairs;
#   transitive check: E_H on human frames against E_H / E_P / E_R on the real-like robot frames of the same
#   held-out states (stage-1 triplets).
# Each stage trains on 64 sequences and is reported (`lidea-align-report`) on 8 held-out sequences (other
# seeds): "before" = the stage's teacher on both domains, "after" = the distilled student. Rerunning skips the
# steps whose output is complete and resumes an interrupted distillation. Run from the repository root with the
# environment active (`make test` or `make demo` creates it):  . .venv/bin/activate
set -euo pipefail
OUT=${OUT:-outputs/distill_sim}
export MUJOCO_GL=osmesa HF_HUB_OFFLINE=1
PAIRS="--task=stack --image_width=64 --image_height=64 --frames_per_sequence=8 --use_videos=false --num_workers=2"

[ -f $OUT/tiny_dinov3/config.json ] || python -m lerobot_lidea.distill.encoders $OUT/tiny_dinov3

run_stage() {  # run_stage STAGE TEACHER
  local stage=$1 teacher=$2 dir=$OUT/stage$1
  [ -f $dir/pairs_train/meta/info.json ] || lidea-sim-pairs --stage=$stage $PAIRS --num_frames=512 --seed=0 \
    --repo_id=local/sim_pairs$stage --root=$dir/pairs_train
  [ -f $dir/pairs_heldout/meta/info.json ] || lidea-sim-pairs --stage=$stage $PAIRS --num_frames=64 --seed=1000 \
    --repo_id=local/sim_pairs${stage}_heldout --root=$dir/pairs_heldout
  if [ ! -f $dir/distill/encoder/distillation.json ]; then
    local resume=false
    if [ -e $dir/distill/checkpoints/last ]; then resume=true; else rm -rf $dir/distill; fi  # no checkpoint yet
    lidea-distill --config_path=configs/distill_tiny.yaml --stage=$stage --teacher=$teacher \
      --pairs.repo_id=local/sim_pairs$stage --pairs.root=$dir/pairs_train --output_dir=$dir/distill --resume=$resume
  fi
  for run in before:$teacher after:$dir/distill/encoder; do
    lidea-align-report --teacher=$teacher --student=${run#*:} --pairs.repo_id=local/sim_pairs${stage}_heldout \
      --pairs.root=$dir/pairs_heldout --output_dir=$dir/align_${run%%:*}
  done
}

run_stage 1 $OUT/tiny_dinov3
run_stage 2 $OUT/stage1/distill/encoder

TRIPLETS=$OUT/transitive/triplets_heldout
[ -f $TRIPLETS/meta/info.json ] || lidea-sim-pairs --stage=1 --real_like_robot=true $PAIRS --num_frames=64 \
  --seed=1000 --repo_id=local/sim_triplets_heldout --root=$TRIPLETS
for run in E_H:$OUT/tiny_dinov3 E_P:$OUT/stage1/distill/encoder E_R:$OUT/stage2/distill/encoder; do
  lidea-align-report --teacher=$OUT/tiny_dinov3 --student=${run#*:} --student_image_key=observation.images.robot \
    --pairs.repo_id=local/sim_triplets_heldout --pairs.root=$TRIPLETS --output_dir=$OUT/transitive/align_${run%%:*}
done

python - "$OUT" <<'PY'
import json, sys
reports = [(f"stage {s} {run}", f"stage{s}/align_{run}") for s in (1, 2) for run in ("before", "after")]
reports += [(f"human vs robot, robot frames by {e}", f"transitive/align_{e}") for e in ("E_H", "E_P", "E_R")]
for name, folder in reports:
    summary = json.load(open(f"{sys.argv[1]}/{folder}/align_report.json"))["summary"]
    print(f"{name}:", {key: round(value, 4) for key, value in summary.items() if value is not None})
PY
