"""A trained policy replays its own demonstration: the train/deploy check of the LIDEA policy.

The policy is trained on a small demo dataset, saved, reloaded the way ``lerobot-eval`` loads it (policy,
pre-processor and post-processor from the checkpoint folder), and fed the dataset's observations without
their actions: the first action of every predicted chunk must be close to the recorded one. With the old
defaults (RISE-2's fixed action range, 4-7x wider than the data, epsilon prediction, no state in the head's
condition) the same training left the positions near the range's middle: see docs/policy.md.

The sim preset no longer puts the TCP state in the condition (its closed-loop shortcut, docs/policy.md); the
check keeps it, so that 200 steps on 4-frame episodes suffice (without it: 1.9 cm, measured 2026-12-25).
"""

from pathlib import Path

import draccus
import pytest
import torch
from contract_fixtures import make_demo_dataset
from lerobot.configs.train import TrainPipelineConfig
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot.utils.constants import ACTION

import lerobot_policy_lidea  # noqa: F401  (registers the plugin)
from lerobot_lidea.dataset import contract
from lerobot_lidea.policy.configuration_lidea import RISE2_ACTION_XYZ_MAX, RISE2_ACTION_XYZ_MIN, LideaConfig
from lerobot_lidea.policy.modeling_lidea import LideaPolicy

REPO_ID = "local/lidea_replay"
SIM_PRESET = Path(__file__).resolve().parents[1] / "configs" / "lidea_sim.yaml"
DETERMINISTIC = [
    "--policy.device=cpu",
    "--policy.augment_translation_m=0",
    "--policy.augment_rotation_deg=0",
    "--policy.color_jitter_p=0",
    "--policy.dropout=0",
]
# What the preset replaced (docs/policy.md): RISE-2's fixed range, epsilon, a readout-only condition, the
# diffusion head's samples alone.
OLD_DEFAULTS = [
    "--policy.action_inference=diffusion",
    "--policy.action_regression_weight=0",
    "--policy.prediction_type=epsilon",
    "--policy.state_condition=false",
    f"--policy.action_xyz_min={list(RISE2_ACTION_XYZ_MIN)}",
    f"--policy.action_xyz_max={list(RISE2_ACTION_XYZ_MAX)}",
]
TRAIN_STEPS = 200
FRAMES_PER_EPISODE = 4
HEIGHT, WIDTH = 24, 32


@pytest.fixture(scope="module")
def dataset_root(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("replay") / "demos"
    make_demo_dataset(root, REPO_ID, FRAMES_PER_EPISODE, HEIGHT, WIDTH)
    return root


def train_save_and_replay(dataset_root: Path, checkpoint: Path, *overrides: str) -> float:
    """Mean distance (m) between replayed first actions and the recorded actions of every frame."""
    cfg = draccus.parse(
        TrainPipelineConfig,
        str(SIM_PRESET),
        args=[f"--dataset.repo_id={REPO_ID}", f"--dataset.root={dataset_root}", *DETERMINISTIC, *overrides],
    )
    delta_timestamps = {ACTION: [i / contract.DEFAULT_FPS for i in cfg.policy.action_delta_indices]}
    dataset = LeRobotDataset(REPO_ID, root=dataset_root, delta_timestamps=delta_timestamps)
    torch.manual_seed(0)
    policy = make_policy(cfg.policy, ds_meta=dataset.meta)
    preprocessor, postprocessor = make_pre_post_processors(cfg.policy, dataset_stats=dataset.meta.stats)
    frames = [dataset[i] for i in range(len(dataset))]
    batch = preprocessor(torch.utils.data.default_collate(frames))
    optimizer = torch.optim.AdamW(policy.parameters(), lr=3e-3)
    for _ in range(TRAIN_STEPS):
        loss, _ = policy.forward(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    policy.save_pretrained(checkpoint)
    preprocessor.save_pretrained(checkpoint)
    postprocessor.save_pretrained(checkpoint)

    # Deployment: everything from the checkpoint folder, observations without their actions.
    loaded = LideaPolicy.from_pretrained(checkpoint)
    deploy_pre, deploy_post = make_pre_post_processors(loaded.config, pretrained_path=str(checkpoint))
    observation = torch.utils.data.default_collate(
        [{k: v for k, v in frame.items() if not k.startswith(ACTION)} for frame in frames]
    )
    torch.manual_seed(1)
    chunk = deploy_post(loaded.predict_action_chunk(deploy_pre(observation)))
    recorded = torch.stack([frame[ACTION][0] for frame in frames])
    return float((chunk[:, 0, :3] - recorded[:, :3]).norm(dim=-1).mean())


def test_saved_policy_replays_its_training_actions(dataset_root, tmp_path):
    error = train_save_and_replay(dataset_root, tmp_path / "new", "--policy.state_condition=true")
    assert error < 0.01, f"replayed first actions are {error:.3f} m from the recorded ones"


@pytest.mark.slow
def test_old_defaults_do_not_replay_within_the_same_budget(dataset_root, tmp_path):
    """The regression the fix removed: same data and steps, the old settings miss by several centimetres."""
    assert train_save_and_replay(dataset_root, tmp_path / "old", *OLD_DEFAULTS) > 0.02


def test_fitted_action_range_spans_the_data_and_is_saved(tmp_path):
    config = LideaConfig(
        device="cpu", push_to_hub=False, action_range_margin_m=0.02, augment_translation_m=0.03
    )
    stats = {
        ACTION: {"min": [0.42, -0.21, 0.02, *[-1.0] * 6, 0.0], "max": [0.69, 0.16, 0.2, *[1.0] * 6, 0.085]}
    }
    config.fit_action_range(stats)
    assert config.action_xyz_min == pytest.approx((0.37, -0.26, -0.03))
    assert config.action_xyz_max == pytest.approx((0.74, 0.21, 0.25))
    config.fit_action_range({})  # already fitted: kept
    assert config.action_xyz_min == pytest.approx((0.37, -0.26, -0.03))
    config._save_pretrained(tmp_path)
    assert LideaConfig.from_pretrained(tmp_path).action_xyz_max == pytest.approx((0.74, 0.21, 0.25))


def test_action_range_needs_both_bounds_and_falls_back_without_statistics():
    with pytest.raises(ValueError, match="both be set"):
        LideaConfig(device="cpu", action_xyz_min=(0.0, 0.0, 0.0))
    without_data = LideaConfig(device="cpu")
    without_data.fit_action_range(None)  # e.g. make_policy(env_cfg=...): RISE-2's range, with a warning
    assert without_data.action_xyz_min == RISE2_ACTION_XYZ_MIN
    assert without_data.action_xyz_max == RISE2_ACTION_XYZ_MAX
