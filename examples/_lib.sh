# Sourced by every example (not run on its own): strict mode, the environment, the size knob and the output
# folder. After `source "$(dirname "$0")/_lib.sh"`, a script calls `claim_output NAME DIR` once and writes only
# under $OUT.
set -euo pipefail
REPO=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
CONFIGS=$REPO/configs
# Offline, headless, CPU rendering, no W&B (each overridable from the caller's environment).
export MUJOCO_GL=${MUJOCO_GL:-osmesa} PYOPENGL_PLATFORM=${PYOPENGL_PLATFORM:-osmesa}
export HF_HUB_OFFLINE=${HF_HUB_OFFLINE:-1} WANDB_MODE=${WANDB_MODE:-disabled}
# The project's venv (`make test` or `make demo` creates it) unless an environment with the commands is active.
command -v lidea-sim-demos >/dev/null || export PATH=$REPO/.venv/bin:$PATH
# TINY=1: every size at its smallest (seconds per step; what tests/test_examples.py runs), else the real size.
TINY=${TINY:-0}

# claim_output NAME DIR: make DIR this example's output folder $OUT. A folder this example made before at the
# same size is reused (finished steps are skipped); anything else that exists is refused, untouched.
claim_output() {
  OUT=$2
  local marker=$OUT/.lidea_example stamp="$1 TINY=$TINY"
  if [ -f "$marker" ]; then
    [ "$(cat "$marker")" = "$stamp" ] && return
    echo "$1: error: $OUT was made by '$(cat "$marker")', not '$stamp'; choose another output folder" >&2
    exit 2
  fi
  if [ -e "$OUT" ] && [ -n "$(ls -A "$OUT")" ]; then
    echo "$1: error: $OUT exists and was not made by this example; choose another output folder" >&2
    exit 2
  fi
  mkdir -p "$OUT"
  echo "$stamp" >"$marker"
}

# step DONE DIR COMMAND...: run COMMAND unless the file DONE exists (the step finished in an earlier run).
# DIR is the step's own folder under $OUT: what an interrupted run left there is removed first.
step() {
  local done=$1 dir=$2
  shift 2
  if [ -e "$done" ]; then
    echo "== done before, skipped: $1 -> $dir"
    return
  fi
  case $dir in "$OUT"/?*) rm -rf "$dir" ;; *) echo "step: $dir is not under $OUT" >&2; exit 1 ;; esac
  echo "== $*"
  "$@"
}
