"""benchmarks/gpu_suite.sh: a tiny CPU run writes one JSON with every result key finite and positive."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
KEYS = (
    "distill_images_per_s",
    "policy_train_step_s",
    "policy_chunk_latency_s",
    "sparse_fwd_bwd_s",
    "filter_and_fill_frames_per_s",
)


@pytest.mark.slow
def test_gpu_suite_tiny_cpu_run_writes_every_key(tmp_path):
    out = tmp_path / "suite.json"
    env = {**os.environ, "PYTHON": sys.executable, "HF_HUB_OFFLINE": "1"}
    command = ["bash", str(REPO / "benchmarks" / "gpu_suite.sh"), "--device=cpu", "--tiny", f"--out={out}"]
    run = subprocess.run(command, capture_output=True, text=True, env=env, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    result = json.loads(out.read_text())
    assert result["device"] == "cpu" and result["tiny"] is True
    for key in KEYS:
        assert isinstance(result[key], float) and math.isfinite(result[key]) and result[key] > 0, key
    assert set(result["seconds"]) == {"distill", "policy", "sparse", "filter_and_fill"}
