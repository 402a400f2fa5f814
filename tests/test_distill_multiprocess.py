"""Distillation over several CPU processes (gloo): distributed Sinkhorn-Knopp, a 2-process run and resume."""

import os
import subprocess
import sys

import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp
from transformers import AutoModel

from lerobot_lidea.distill.encoders import make_tiny_dinov3
from lerobot_lidea.distill.losses import sinkhorn_knopp
from lerobot_lidea.distill.synthetic_pairs import write_synthetic_pairs
from lerobot_lidea.distill.trainer import check_process_count

CONFIGS = os.path.join(os.path.dirname(__file__), "..", "configs")


def _sinkhorn_worker(rank: int, init_file: str, logits: torch.Tensor, out_dir: str) -> None:
    dist.init_process_group("gloo", init_method=f"file://{init_file}", rank=rank, world_size=2)
    try:
        half = logits.chunk(2)[rank]
        torch.save(
            sinkhorn_knopp(half, teacher_temp=0.05, n_iterations=3), os.path.join(out_dir, f"{rank}.pt")
        )
    finally:
        dist.destroy_process_group()


def test_sinkhorn_over_two_processes_equals_one_process_on_the_whole_batch(tmp_path):
    logits = torch.randn(10, 7, generator=torch.Generator().manual_seed(0))
    mp.spawn(_sinkhorn_worker, args=(str(tmp_path / "init"), logits, str(tmp_path)), nprocs=2, join=True)
    distributed = torch.cat([torch.load(tmp_path / f"{rank}.pt") for rank in range(2)])
    torch.testing.assert_close(distributed, sinkhorn_knopp(logits, teacher_temp=0.05, n_iterations=3))


def test_process_count_mismatch_is_refused():
    check_process_count(2, {"WORLD_SIZE": "2"})
    check_process_count(1, {})
    with pytest.raises(RuntimeError, match="ACCELERATE_USE_CPU=1 torchrun"):
        check_process_count(1, {"WORLD_SIZE": "2"})


def _distill(tmp_path, steps: int, resume: bool) -> subprocess.CompletedProcess:
    command = [
        sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
        "-m", "lerobot_lidea.distill.cli_distill",
        f"--config_path={CONFIGS}/distill_tiny.yaml",
        f"--teacher={tmp_path / 'teacher'}",
        "--pairs.repo_id=local/pairs",
        f"--pairs.root={tmp_path / 'pairs'}",
        f"--output_dir={tmp_path / 'run'}",
        f"--steps={steps}",
        "--batch_size=2",
        "--crops.teacher_size=[32,32]",
        "--crops.global_size=32",
        "--crops.local_size=16",
        "--crops.n_local=2",
        "--head_mode=warmup",
        "--head.warmup_steps=2",
        "--loss.koleo_weight=0.1",
        "--save_freq=2",
        "--log_freq=2",
        f"--resume={str(resume).lower()}",
    ]  # fmt: skip
    env = {**os.environ, "ACCELERATE_USE_CPU": "1", "OMP_NUM_THREADS": "1"}
    return subprocess.run(command, env=env, capture_output=True, text=True, timeout=600)


def test_two_process_run_checkpoints_every_process_and_resumes(tmp_path):
    make_tiny_dinov3(tmp_path / "teacher")
    write_synthetic_pairs(tmp_path / "pairs", stage=1, n_episodes=2, n_frames=4, height=32, width=32)
    first = _distill(tmp_path, steps=4, resume=False)
    assert first.returncode == 0, first.stderr[-3000:]
    checkpoint = tmp_path / "run" / "checkpoints" / "000004"
    assert {"random_states_0.pkl", "random_states_1.pkl"} <= {p.name for p in checkpoint.iterdir()}
    assert first.stdout.count("encoder written to") == 1  # the main process reports, once
    resumed = _distill(tmp_path, steps=6, resume=True)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert (tmp_path / "run" / "checkpoints" / "last").resolve().name == "000006"
    AutoModel.from_pretrained(tmp_path / "run" / "encoder")
