"""Hybrid-cloud cache: cached = live pre-processed batches, keys and invalidation, resume, CLI errors."""

import ast
import dataclasses
import json
import shutil
from pathlib import Path

import draccus
import numpy as np
import pytest
import torch
from contract_fixtures import make_demo_dataset
from lerobot.configs.train import TrainPipelineConfig
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot.processor.converters import batch_to_transition, transition_to_batch
from lerobot.utils.constants import ACTION

import lerobot_policy_lidea  # noqa: F401  (registers the plugin)
from lerobot_lidea.dataset import contract
from lerobot_lidea.policy import cloud_cache_cli
from lerobot_lidea.policy.configuration_lidea import LideaConfig
from lerobot_lidea.policy.processor_lidea import make_filter_and_fill_step
from lerobot_lidea.processors import cloud_cache, filter_and_fill
from lerobot_lidea.processors.cloud_cache import (
    BLOCKS_DIR,
    META_FILE,
    HybridCloudCache,
    build_hybrid_cloud_cache,
    dataset_fingerprint,
)
from lerobot_lidea.utils.cli import CommandExit

REPO_ID = "local/cloud_cache"
TINY_PRESET = Path(__file__).resolve().parents[1] / "configs" / "lidea_tiny.yaml"
FLAGS = ["--policy.device=cpu", "--policy.voxel_size=0.02", "--policy.gripper_point_spacing=0.02"]


@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("cloud_cache") / "demos"
    make_demo_dataset(root, repo_id=REPO_ID, frames_per_episode=3)  # robot frames 0-2, human frames 3-5
    return root


@pytest.fixture(scope="module")
def preset(root) -> LideaConfig:
    """The tiny preset's policy as ``lerobot-train`` parses it (parsed once: draccus takes seconds)."""
    args = [f"--dataset.repo_id={REPO_ID}", f"--dataset.root={root}", *FLAGS]
    return draccus.parse(TrainPipelineConfig, str(TINY_PRESET), args=args).policy


@pytest.fixture(scope="module")
def cache_dir(root, preset, tmp_path_factory) -> Path:
    step = make_filter_and_fill_step(preset, training=False)
    out = tmp_path_factory.mktemp("built") / "clouds"
    return build_hybrid_cloud_cache(LeRobotDataset(REPO_ID, root=root), step, out, frames_per_block=4)


def _training_batch(root: Path, rows: list[int]) -> dict:
    dataset = LeRobotDataset(
        REPO_ID, root=root, delta_timestamps={ACTION: [i / contract.DEFAULT_FPS for i in range(20)]}
    )
    return torch.utils.data.default_collate([dataset[i] for i in rows])


def _preprocessor(root: Path, policy: LideaConfig):
    dataset = LeRobotDataset(REPO_ID, root=root)
    make_policy(policy, ds_meta=dataset.meta)  # features + the dataset metadata, as lerobot-train does
    return make_pre_post_processors(policy, dataset_stats=dataset.meta.stats)[0]


def _no_live_filtering(*args, **kwargs):
    raise AssertionError("filter_and_fill ran")


def test_cached_path_gives_identical_preprocessed_batches_and_deployment_stays_live(
    root, preset, cache_dir, monkeypatch
):
    meta = json.loads((cache_dir / META_FILE).read_text())
    assert meta["dataset"]["num_frames"] == 6 and not (cache_dir.parent / "clouds.partial").exists()
    assert sorted(p.name for p in cache_dir.iterdir()) == [
        "colors.npy",
        META_FILE,
        "offsets.npy",
        "points.npy",
    ]
    batch = _training_batch(root, [4, 0, 5, 2])  # human and robot frames, out of order
    # colour jitter of every sample: the same seed must draw the same jitter on both paths
    live = _preprocessor(root, dataclasses.replace(preset, color_jitter_p=1.0))
    cached = _preprocessor(
        root, dataclasses.replace(preset, color_jitter_p=1.0, hybrid_cloud_cache=str(cache_dir))
    )
    torch.manual_seed(0)
    expected = live(dict(batch))
    with monkeypatch.context() as patch:
        patch.setattr(filter_and_fill, "filter_and_fill", _no_live_filtering)
        torch.manual_seed(0)
        got = cached(dict(batch))
    assert expected.keys() == got.keys()
    for key, value in expected.items():
        if isinstance(value, torch.Tensor):
            assert torch.equal(value, got[key]), key
    assert int(got[contract.POINTCLOUD_MASK_KEY].sum()) > 0
    # a deployment observation carries no frame index: filtered live by filter_and_fill
    observation = {k: v for k, v in batch.items() if k.startswith("observation.")}
    monkeypatch.setattr(filter_and_fill, "filter_and_fill", _no_live_filtering)
    with pytest.raises(AssertionError, match="filter_and_fill ran"):
        cached(observation)


def test_gripper_settings_reuse_the_cache_and_background_settings_or_dataset_refuse_it(
    root, preset, cache_dir
):
    batch = _training_batch(root, [1, 3])
    cache = {"hybrid_cloud_cache": str(cache_dir)}

    def run(observation: dict = batch, dataset_meta=None, **changes) -> dict:
        step = make_filter_and_fill_step(dataclasses.replace(preset, **changes), dataset_meta=dataset_meta)
        return transition_to_batch(step(batch_to_transition(dict(observation))))

    # after the cache: another gripper sampling and point budget, filled from the batch's own state
    after_cache = {"gripper_point_spacing": 0.01, "max_points": 600}
    live, cached = run(**after_cache), run(**after_cache, **cache)
    assert torch.equal(live[contract.POINTCLOUD_KEY], cached[contract.POINTCLOUD_KEY])
    moved = {**batch, contract.STATE_KEY: batch[contract.STATE_KEY] + torch.tensor([0.05] + [0.0] * 9)}
    shifted, unshifted = run(moved, **cache), run(**cache)
    gripper = (
        shifted[contract.POINTCLOUD_MASK_KEY]
        & ~run(fill_gripper=False, **cache)[contract.POINTCLOUD_MASK_KEY]
    )
    torch.testing.assert_close(
        shifted[contract.POINTCLOUD_KEY][..., 0][gripper],
        unshifted[contract.POINTCLOUD_KEY][..., 0][gripper] + 0.05,
    )

    with pytest.raises(ValueError, match="filter-and-fill setting.*voxel_size"):
        run(voxel_size=0.03, **cache)
    signature = make_filter_and_fill_step(preset).cache_signature()
    with pytest.raises(ValueError, match="filter_human"):
        HybridCloudCache(cache_dir, {**signature, "filter_human": False})
    edited = root.parent / "edited"
    shutil.copytree(root, edited)
    with (edited / "meta" / "info.json").open("a") as file:
        file.write("\n")
    edited_meta = LeRobotDataset(REPO_ID, root=edited).meta
    with pytest.raises(ValueError, match="another dataset.*metadata_sha256"):
        HybridCloudCache(cache_dir, signature, dataset_fingerprint(edited_meta))
    own = dataset_fingerprint(LeRobotDataset(REPO_ID, root=root).meta)
    assert len(HybridCloudCache(cache_dir, signature, own)) == 6
    with pytest.raises(FileNotFoundError, match="not a finished hybrid-cloud cache"):
        HybridCloudCache(cache_dir.parent / "missing", signature)


def test_interrupted_build_resumes_to_the_same_cache_and_never_looks_finished(
    root, preset, cache_dir, tmp_path
):
    dataset = LeRobotDataset(REPO_ID, root=root)
    step = make_filter_and_fill_step(preset, training=False)
    out = tmp_path / "clouds"
    original = cloud_cache._BlockClouds.__getitem__
    computed = []

    def interrupted(self, i):
        if self.blocks[i] == 1 and "interrupted" not in computed:
            computed.append("interrupted")
            raise KeyboardInterrupt
        computed.append(self.blocks[i])
        return original(self, i)

    cloud_cache._BlockClouds.__getitem__ = interrupted
    try:
        with pytest.raises(KeyboardInterrupt):
            build_hybrid_cloud_cache(dataset, step, out, frames_per_block=4)
        assert not out.exists() and (tmp_path / "clouds.partial" / BLOCKS_DIR / "block-000000.npz").is_file()
        other = make_filter_and_fill_step(dataclasses.replace(preset, voxel_size=0.03), training=False)
        with pytest.raises(ValueError, match="partial cache for another dataset or other filter settings"):
            build_hybrid_cloud_cache(dataset, other, out, frames_per_block=4)
        build_hybrid_cloud_cache(dataset, step, out, frames_per_block=4)
    finally:
        cloud_cache._BlockClouds.__getitem__ = original
    assert computed == [0, "interrupted", 1]  # the rerun computed only the missing block
    assert not (tmp_path / "clouds.partial").exists()
    for name in ("points.npy", "colors.npy", "offsets.npy"):
        np.testing.assert_array_equal(np.load(out / name), np.load(cache_dir / name))
    with pytest.raises(FileExistsError, match="exists; choose a new folder"):
        build_hybrid_cloud_cache(dataset, step, out)
    foreign = tmp_path / "foreign.partial"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(FileExistsError, match="not a partial hybrid-cloud cache"):
        build_hybrid_cloud_cache(dataset, step, tmp_path / "foreign")
    assert (foreign / "notes.txt").read_text() == "mine"


def test_cli_builds_from_a_train_config_with_workers_and_names_bad_flags(root, cache_dir, tmp_path, capsys):
    out = tmp_path / "cli"
    args = [f"--dataset.repo_id={REPO_ID}", f"--dataset.root={root}", f"--output_dir={out}"]
    cloud_cache_cli.main([*args, f"--train_config={TINY_PRESET}", *FLAGS, "--num_workers=1"])
    assert json.loads((out / META_FILE).read_text()) == json.loads((cache_dir / META_FILE).read_text())
    np.testing.assert_array_equal(np.load(out / "points.npy"), np.load(cache_dir / "points.npy"))
    bad = [
        ([f"--dataset.repo_id={REPO_ID}", f"--dataset.root={tmp_path}", "--output_dir=x"], "--dataset.root="),
        ([*args, "--train_config=missing.yaml"], "--train_config=missing.yaml: no such file"),
        ([*args, f"--policy_path={tmp_path}"], "--policy_path=.*no config.json"),
        ([*args, "--num_workers=-1"], "--num_workers must be >= 0"),
        (args, "--output_dir=.* exists"),
    ]
    for argv, message in bad:
        with pytest.raises(CommandExit, match=message):
            cloud_cache_cli.main(argv)
    errors = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    prefix = f"{cloud_cache_cli.PROG}: error: "
    assert len(errors) == len(bad) and all(line.startswith(prefix) for line in errors)


def test_the_processors_layer_imports_nothing_above_it():
    """``processors/`` (layer 1) sits below ``policy/``; the cache CLI is ``policy/cloud_cache_cli.py``."""
    allowed = {"dataset", "geometry", "vision", "utils", "processors"}
    for path in Path(cloud_cache.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("lerobot_lidea."):
                assert node.module.split(".")[1] in allowed, f"{path.name} imports {node.module}"
