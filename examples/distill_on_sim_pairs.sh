#!/usr/bin/env bash
# Stage-1 distillation evidence on simulator pairs, CPU, about 7 minutes on 2 cores (docs/distillation.md):
# a tiny random DINOv3 teacher, 64 training sequences and 8 held-out sequences (other seeds) of paired
# human / pseudo-robot frames, `lidea-distill` with the tiny preset, then `lidea-align-report` on the held-out
# sequences for the unaligned teacher ("before") and the distilled student ("after"). Rerunning skips the
# steps whose output is complete.
set -euo pipefail
OUT=${OUT:-outputs/distill_sim}
export MUJOCO_GL=osmesa HF_HUB_OFFLINE=1
PAIRS="--stage=1 --task=stack --image_width=64 --image_height=64 --frames_per_sequence=8 --use_videos=false"

[ -f $OUT/tiny_dinov3/config.json ] || python -m lerobot_lidea.distill.encoders $OUT/tiny_dinov3
[ -f $OUT/pairs_train/meta/info.json ] || lidea-sim-pairs $PAIRS --num_frames=512 --seed=0 \
  --repo_id=local/sim_pairs_train --root=$OUT/pairs_train --num_workers=2
[ -f $OUT/pairs_heldout/meta/info.json ] || lidea-sim-pairs $PAIRS --num_frames=64 --seed=1000 \
  --repo_id=local/sim_pairs_heldout --root=$OUT/pairs_heldout --num_workers=2

if [ ! -f $OUT/distill/encoder/distillation.json ]; then
  RESUME=false
  if [ -e $OUT/distill/checkpoints/last ]; then RESUME=true; else rm -rf $OUT/distill; fi  # no checkpoint yet
  lidea-distill --config_path=configs/distill_tiny.yaml --teacher=$OUT/tiny_dinov3 \
    --pairs.repo_id=local/sim_pairs_train --pairs.root=$OUT/pairs_train --output_dir=$OUT/distill --resume=$RESUME
fi

for RUN in before:$OUT/tiny_dinov3 after:$OUT/distill/encoder; do
  lidea-align-report --teacher=$OUT/tiny_dinov3 --student=${RUN#*:} --pairs.repo_id=local/sim_pairs_heldout \
    --pairs.root=$OUT/pairs_heldout --output_dir=$OUT/align_${RUN%%:*}
done
python - "$OUT" <<'PY'
import json, sys
for run in ("before", "after"):
    summary = json.load(open(f"{sys.argv[1]}/align_{run}/align_report.json"))["summary"]
    print(run, {key: round(value, 4) for key, value in summary.items() if value is not None})
PY
