"""``lerobot-train`` under ``accelerate launch`` with two CPU processes, reading both caches."""

import json
import os
import subprocess
import sys
from pathlib import Path

import draccus
import pytest
from contract_fixtures import make_demo_dataset
from lerobot.configs.train import TrainPipelineConfig
from lerobot.datasets.lerobot_dataset import LeRobotDataset

import lerobot_policy_lidea  # noqa: F401  (registers the plugin)
from lerobot_lidea.policy.feature_cache import precompute_dense_features
from lerobot_lidea.policy.processor_lidea import make_dense_features_step, make_filter_and_fill_step
from lerobot_lidea.processors.cloud_cache import build_hybrid_cloud_cache

REPO_ID = "local/accelerate_fixture"
TINY_PRESET = Path(__file__).resolve().parents[1] / "configs" / "lidea_tiny.yaml"
FLAGS = ["--policy.device=cpu", "--policy.voxel_size=0.02", "--policy.color_jitter_p=0"]


@pytest.mark.slow
def test_two_process_lerobot_train_reads_the_caches_and_checkpoints(tmp_path):
    root = tmp_path / "demos"
    make_demo_dataset(root, repo_id=REPO_ID, frames_per_episode=4)
    args = [f"--dataset.repo_id={REPO_ID}", f"--dataset.root={root}", *FLAGS]
    policy = draccus.parse(TrainPipelineConfig, str(TINY_PRESET), args=args).policy
    dataset = LeRobotDataset(REPO_ID, root=root)
    clouds = build_hybrid_cloud_cache(
        dataset, make_filter_and_fill_step(policy, training=False), tmp_path / "c"
    )
    features = precompute_dense_features(
        dataset, make_dense_features_step(policy, training=False), tmp_path / "f"
    )
    # `--cpu --num_processes=2` would start one process (accelerate leaves multi-CPU to MPI); `--multi_gpu`
    # starts two through torchrun, and lerobot-train's Accelerator(cpu=True) joins them over gloo.
    # --log_freq=1: the log step's cross-rank metric reduce needs the same metric keys on every rank.
    command = [
        sys.executable, "-m", "accelerate.commands.launch", "--multi_gpu", "--num_processes=2",
        "--num_machines=1", "--mixed_precision=no", "--dynamo_backend=no", "--main_process_port=0",
        str(Path(sys.executable).parent / "lerobot-train"),
        f"--config_path={TINY_PRESET}", *args,
        f"--policy.hybrid_cloud_cache={clouds}", f"--policy.dense_feature_cache={features}",
        "--steps=2", "--batch_size=2", "--save_freq=2", "--log_freq=1", f"--output_dir={tmp_path / 'train'}",
    ]  # fmt: skip
    env = {**os.environ, "OMP_NUM_THREADS": "1", "HF_HUB_OFFLINE": "1", "WANDB_MODE": "disabled"}
    run = subprocess.run(command, env=env, capture_output=True, text=True, timeout=540)
    assert run.returncode == 0, run.stderr[-4000:]
    assert "effective batch size: 4" in run.stdout + run.stderr  # 2 processes x batch 2
    checkpoint = tmp_path / "train" / "checkpoints" / "last" / "pretrained_model"
    assert (checkpoint / "model.safetensors").is_file()
    steps = json.loads((checkpoint / "policy_preprocessor.json").read_text())["steps"]
    configs = {step["registry_name"]: step["config"] for step in steps if "registry_name" in step}
    assert configs["lidea_filter_and_fill"]["hybrid_cloud_cache"] == str(clouds)
    assert configs["lidea_filter_and_fill"]["cache_dataset"]["num_frames"] == 8
    assert configs["lidea_dense_features"]["feature_cache"] == str(features)
