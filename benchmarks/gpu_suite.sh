#!/usr/bin/env bash
# One-GPU benchmark suite -> one JSON (see benchmarks/gpu_suite.py). Flags: --device=cuda|cpu, --tiny, --out=PATH.
#   bash benchmarks/gpu_suite.sh --device=cuda --out=gpu_suite.json
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
python="${PYTHON:-$repo/.venv/bin/python}"
[[ -x "$python" ]] || python=python
exec "$python" "$repo/benchmarks/gpu_suite.py" "$@"
