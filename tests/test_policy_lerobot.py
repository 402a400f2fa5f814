"""The lidea policy in LeRobot: factory, processors, lerobot_train, checkpoints, batch checks, overfit."""

import dataclasses
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import draccus
import pytest
import torch
from contract_fixtures import FIXTURE_HEIGHT, FIXTURE_WIDTH, demo_frame, make_demo_dataset
from lerobot.configs.train import TrainPipelineConfig
from lerobot.configs.types import FeatureType, PolicyFeature
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.factory import (
    get_policy_class,
    make_policy,
    make_policy_config,
    make_pre_post_processors,
)
from lerobot.processor import PolicyProcessorPipeline
from lerobot.utils.constants import ACTION

import lerobot_policy_lidea  # noqa: F401  (registers the plugin)
from lerobot_lidea.dataset import contract
from lerobot_lidea.policy.configuration_lidea import LideaConfig
from lerobot_lidea.policy.dense_features_step import dense_features_key
from lerobot_lidea.policy.modeling_lidea import LideaPolicy, mixing_weights

REPO_ID = "local/lidea_fixture"
TINY_PRESET = Path(__file__).resolve().parents[1] / "configs" / "lidea_tiny.yaml"
FAST = [  # on top of the tiny preset: 2 cm voxels, no augmentation noise, for quick deterministic tests
    "--policy.device=cpu",
    "--policy.voxel_size=0.02",
    "--policy.augment_translation_m=0",
    "--policy.augment_rotation_deg=0",
    "--policy.color_jitter_p=0",
    "--policy.dropout=0",
]


@pytest.fixture(scope="module")
def dataset_root(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("lidea_policy") / "demos"
    make_demo_dataset(root, repo_id=REPO_ID, frames_per_episode=3)
    return root


def _train_config(dataset_root: Path, *args: str) -> TrainPipelineConfig:
    return draccus.parse(
        TrainPipelineConfig,
        str(TINY_PRESET),
        args=[f"--dataset.repo_id={REPO_ID}", f"--dataset.root={dataset_root}", *FAST, *args],
    )


@dataclass
class Prepared:
    config: LideaConfig
    dataset: LeRobotDataset
    preprocessor: PolicyProcessorPipeline
    postprocessor: PolicyProcessorPipeline
    batch: dict  # pre-processed robot frames 0, 1 and human frame 3

    def policy(self, **changes) -> LideaPolicy:
        torch.manual_seed(0)
        return LideaPolicy(dataclasses.replace(self.config, **changes))

    def batch_copy(self) -> dict:
        return {k: v.clone() if isinstance(v, torch.Tensor) else v for k, v in self.batch.items()}


@pytest.fixture(scope="module")
def prepared(dataset_root) -> Prepared:
    cfg = _train_config(dataset_root)
    delta_timestamps = {ACTION: [i / contract.DEFAULT_FPS for i in cfg.policy.action_delta_indices]}
    dataset = LeRobotDataset(REPO_ID, root=dataset_root, delta_timestamps=delta_timestamps)
    make_policy(cfg.policy, ds_meta=dataset.meta)  # fills the config's features like lerobot-train does
    preprocessor, postprocessor = make_pre_post_processors(cfg.policy, dataset_stats=dataset.meta.stats)
    batch = preprocessor(torch.utils.data.default_collate([dataset[i] for i in (0, 1, 3)]))
    return Prepared(cfg.policy, dataset, preprocessor, postprocessor, batch)


def test_plugin_import_alone_registers_the_processor_steps_of_saved_pipelines():
    code = (
        "import lerobot_policy_lidea\n"
        "from lerobot.processor import ProcessorStepRegistry\n"
        "print(ProcessorStepRegistry.get('lidea_dense_features').__name__)\n"
        "print(ProcessorStepRegistry.get('lidea_filter_and_fill').__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == ["DenseFeaturesProcessorStep", "FilterAndFillProcessorStep"]


def test_lerobot_factory_resolves_config_policy_and_processors():
    config = make_policy_config("lidea", device="cpu", push_to_hub=False)
    assert isinstance(config, LideaConfig) and config.action_delta_indices == list(range(20))
    assert get_policy_class("lidea") is LideaPolicy


def test_preprocessor_builds_cloud_and_routed_features_with_standard_step_names(prepared):
    names = [type(step).__name__ for step in prepared.preprocessor.steps]
    assert names == [
        "RenameObservationsProcessorStep",
        "AddBatchDimensionProcessorStep",
        "RawArmObservationStep",
        "FilterAndFillProcessorStep",
        "DeviceProcessorStep",
        "NormalizerProcessorStep",
        "DenseFeaturesProcessorStep",
    ]
    batch = prepared.batch
    assert batch[contract.POINTCLOUD_KEY].shape == (3, prepared.config.max_points, 6)
    assert bool(batch[contract.POINTCLOUD_MASK_KEY].any(1).all())
    assert batch[dense_features_key()].shape == (3, 48, 6, 10)
    # identity normalisation: calibration and state reach the policy untouched
    raw = LeRobotDataset(REPO_ID, root=prepared.dataset.root)[0]
    torch.testing.assert_close(batch[contract.extrinsics_key()][0], raw[contract.extrinsics_key()])
    torch.testing.assert_close(batch[contract.STATE_KEY][0], raw[contract.STATE_KEY])


def test_policy_overfits_a_tiny_mixed_dataset(prepared):
    # x0 ("sample") prediction: epsilon prediction needs far more steps for the same drop (docs/policy.md)
    policy = prepared.policy(prediction_type="sample")
    batch = prepared.batch
    optimizer = torch.optim.AdamW(policy.parameters(), lr=3e-3)

    def fixed_noise_loss() -> float:
        policy.eval()
        with torch.no_grad():
            readout, _ = policy.model.encode(batch, *policy.model.observation_geometry(batch))
            target = policy.model.action_normalizer.normalize(batch[ACTION])
            generator = torch.Generator().manual_seed(0)
            loss = torch.stack([policy.model.head.loss(target, readout, generator) for _ in range(4)]).mean()
        policy.train()
        return loss.item()

    initial = fixed_noise_loss()
    for _ in range(20):
        loss, _ = policy.forward(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    assert fixed_noise_loss() <= 0.1 * initial
    assert policy.model.cloud_encoder.stem[0].weight.grad.abs().sum() > 0
    assert policy.model.image_projection.weight.grad.abs().sum() > 0


def test_save_and_load_give_identical_actions_for_a_fixed_seed(prepared, tmp_path):
    policy = prepared.policy(human_sampling_ratio=0.3).eval()
    policy.save_pretrained(tmp_path)
    prepared.preprocessor.save_pretrained(tmp_path)
    prepared.postprocessor.save_pretrained(tmp_path)
    loaded = LideaPolicy.from_pretrained(tmp_path)
    loaded_preprocessor = PolicyProcessorPipeline.from_pretrained(tmp_path, "policy_preprocessor.json")
    assert loaded.config.human_sampling_ratio == 0.3
    raw = torch.utils.data.default_collate([prepared.dataset[i] for i in (0, 1, 3)])
    reloaded_batch = loaded_preprocessor(raw)
    torch.testing.assert_close(reloaded_batch[dense_features_key()], prepared.batch[dense_features_key()])
    torch.manual_seed(7)
    expected = policy.predict_action_chunk(prepared.batch)
    torch.manual_seed(7)
    actual = loaded.predict_action_chunk(reloaded_batch)
    torch.testing.assert_close(actual, expected)
    assert expected.shape == (3, 20, contract.STATE_DIM)


def test_select_action_queues_a_chunk_and_ensembling_replans(prepared):
    policy = prepared.policy(n_action_steps=5).eval()
    observation = {k: v for k, v in prepared.batch.items() if k != ACTION}
    torch.manual_seed(0)
    chunk = policy.predict_action_chunk(observation)
    torch.manual_seed(0)
    actions = [policy.select_action(observation) for _ in range(5)]
    torch.testing.assert_close(torch.stack(actions, 1), chunk[:, :5])
    assert prepared.postprocessor(actions[0]).shape == (3, contract.STATE_DIM)
    ensembling = prepared.policy(n_action_steps=5, temporal_ensemble_mode="avg").eval()
    steps = [ensembling.select_action(observation) for _ in range(7)]
    assert len(ensembling._ensembler._chunks) == 2 and steps[6].shape == (3, contract.STATE_DIM)


def test_human_sampling_ratio_reweights_the_per_sample_loss(prepared):
    policy = prepared.policy().train()
    batch = prepared.batch
    torch.manual_seed(3)
    unweighted, info = policy.forward(batch, reduction="none")
    policy.config.human_sampling_ratio = 0.8
    torch.manual_seed(3)
    weighted, _ = policy.forward(batch, reduction="none")
    ids = batch[contract.EMBODIMENT_KEY].reshape(-1).long()
    assert ids.tolist() == [0, 0, 1]
    torch.testing.assert_close(weighted, unweighted * mixing_weights(ids, 0.8))
    assert (weighted[2] / unweighted[2]).item() == pytest.approx(0.8 * 3)
    assert info["human_fraction"] == pytest.approx(1 / 3)
    # The same keys on every batch (ranks reduce metrics key by key); the parts add up to the mean loss.
    assert info["loss_human_part"] == pytest.approx(unweighted[2].item() / 3, rel=1e-5)
    assert info["loss_human_part"] + info["loss_robot_part"] == pytest.approx(
        unweighted.mean().item(), rel=1e-5
    )


@pytest.mark.parametrize(
    ("corrupt", "message"),
    [
        (lambda b: b.pop(contract.POINTCLOUD_KEY), "missing 'observation.pointcloud'"),
        (lambda b: b.pop(dense_features_key()), "lidea_dense_features"),
        (lambda b: b.__setitem__(ACTION, b[ACTION][:, :5]), r"'action' must have shape \(3, 20, 10\)"),
        (
            lambda b: b.__setitem__(dense_features_key(), b[dense_features_key()][:, :10]),
            "dense_features.front",
        ),
        (lambda b: b[contract.extrinsics_key()].__setitem__((0, 3), float("nan")), "T_base_cam.*NaN"),
        (
            lambda b: b[ACTION].__setitem__((1, 0, 0), float("inf")),
            r"'action' contains NaN or inf values \(sample 1, episode 0, dataset index 1\)",
        ),
        (
            lambda b: b[contract.POINTCLOUD_KEY].__setitem__((2, 0, 0), float("nan")),
            r"valid points \(sample 2, episode 1, dataset index 3\)",
        ),
        (lambda b: b[contract.EMBODIMENT_KEY].__setitem__(0, 3.0), r"0 \(robot\) or 1 \(human\)"),
    ],
)
def test_bad_batches_fail_with_a_message_naming_the_key(prepared, corrupt, message):
    policy = prepared.policy()
    bad = prepared.batch_copy()
    corrupt(bad)
    with pytest.raises((KeyError, ValueError), match=message):
        policy.forward(bad)


def _single_embodiment_dataset(root: Path, repo_id: str, embodiment: contract.Embodiment) -> LeRobotDataset:
    dataset = LeRobotDataset.create(
        repo_id,
        fps=contract.DEFAULT_FPS,
        features=contract.demo_features(FIXTURE_HEIGHT, FIXTURE_WIDTH),
        root=root,
        robot_type=contract.ROBOT_TYPE,
        use_videos=False,
    )
    for frame in range(3):
        dataset.add_frame(demo_frame(embodiment, frame, FIXTURE_HEIGHT, FIXTURE_WIDTH))
    dataset.save_episode()
    dataset.finalize()
    return LeRobotDataset(repo_id, root=root)


def test_lerobot_train_on_merged_human_and_robot_datasets_and_checkpoint_reload(tmp_path):
    from lerobot.datasets.dataset_tools import merge_datasets
    from lerobot.scripts.lerobot_train import train

    robot = _single_embodiment_dataset(tmp_path / "robot", "local/robot", contract.Embodiment.ROBOT)
    human = _single_embodiment_dataset(tmp_path / "human", "local/human", contract.Embodiment.HUMAN)
    merged_root = tmp_path / "mixed"
    merged = merge_datasets([robot, human], output_repo_id=REPO_ID, output_dir=merged_root)
    assert merged.meta.total_episodes == 2

    output_dir = tmp_path / "train"
    cfg = _train_config(
        merged_root,
        "--steps=2",
        "--batch_size=3",
        "--save_freq=2",
        "--log_freq=1",
        "--policy.human_sampling_ratio=0.5",
        f"--output_dir={output_dir}",
    )
    train(cfg)
    checkpoint = output_dir / "checkpoints" / "last" / "pretrained_model"
    assert (checkpoint / "model.safetensors").is_file() and (
        checkpoint / "policy_preprocessor.json"
    ).is_file()
    policy = LideaPolicy.from_pretrained(checkpoint)
    assert policy.config.human_sampling_ratio == 0.5
    preprocessor, postprocessor = make_pre_post_processors(policy.config, pretrained_path=str(checkpoint))
    frame = torch.utils.data.default_collate([LeRobotDataset(REPO_ID, root=merged_root)[4]])
    observation = {k: v for k, v in frame.items() if k.startswith("observation.")}
    action = postprocessor(policy.select_action(preprocessor(observation)))
    assert action.shape == (1, contract.STATE_DIM) and torch.isfinite(action).all()


def test_model_card_renders_the_lidea_template_offline(prepared):
    from lerobot_lidea.policy.model_card import render_model_card

    policy = prepared.policy(human_sampling_ratio=0.4, repo_id="me/lidea_stack")
    card = render_model_card(policy, REPO_ID, None, ["sim"], dataset_meta=prepared.dataset.meta)
    text = str(card)
    assert "# LIDEA policy: me/lidea_stack" in text and "E_H (human frames) | `random-init`" in text
    assert "Human share of the loss | 0.4" in text and "- sim" in text
    assert "observation.camera.front.T_base_cam" in text and "{{" not in text


def test_config_without_depth_or_with_a_wrong_action_is_rejected_by_name():
    config = make_policy_config("lidea", device="cpu", push_to_hub=False)
    config.input_features = {
        contract.rgb_key(): PolicyFeature(FeatureType.VISUAL, (3, 48, 64)),
        contract.STATE_KEY: PolicyFeature(FeatureType.STATE, (10,)),
    }
    config.output_features = {ACTION: PolicyFeature(FeatureType.ACTION, (10,))}
    with pytest.raises(ValueError, match="observation.images.front_depth"):
        LideaPolicy(config)
    config.input_features.update(
        {
            contract.depth_key(): PolicyFeature(FeatureType.VISUAL, (1, 48, 64)),
            contract.intrinsics_key(): PolicyFeature(FeatureType.STATE, (9,)),
            contract.extrinsics_key(): PolicyFeature(FeatureType.STATE, (16,)),
        }
    )
    config.output_features = {ACTION: PolicyFeature(FeatureType.ACTION, (7,))}
    with pytest.raises(ValueError, match=r"shape \(10,\)"):
        LideaPolicy(config)


def _translated(batch: dict, offset: torch.Tensor) -> dict:
    """The same observation with the whole scene, the camera and the TCP moved by ``offset`` (metres)."""
    moved = {k: v.clone() if isinstance(v, torch.Tensor) else v for k, v in batch.items()}
    moved[contract.POINTCLOUD_KEY][..., :3] += offset
    T_base_cam = moved[contract.extrinsics_key()].view(-1, 4, 4)
    T_base_cam[:, :3, 3] += offset
    moved[contract.STATE_KEY][:, :3] += offset
    return moved


@pytest.mark.parametrize(
    ("tcp_centred", "located_tokens"), [(True, False), (True, True), (False, False), (False, True)]
)
def test_tcp_centred_policy_moves_its_chunk_with_a_translated_scene(prepared, tcp_centred, located_tokens):
    symmetric = {"action_xyz_min": (-0.6,) * 3, "action_xyz_max": (0.6,) * 3} if tcp_centred else {}
    located = {"token_positions": "centroid", "readout_value_positions": True} if located_tokens else {}
    policy = prepared.policy(tcp_centred=tcp_centred, state_condition=True, **symmetric, **located).eval()
    offset = torch.tensor([0.25, -0.125, 0.0625])
    generator = torch.Generator().manual_seed(3)
    noise = torch.randn(3, policy.config.chunk_size, contract.STATE_DIM, generator=generator)
    chunk = policy.predict_action_chunk(prepared.batch_copy(), noise=noise)
    moved = policy.predict_action_chunk(_translated(prepared.batch, offset), noise=noise)
    expected = torch.cat([chunk[..., :3] + offset, chunk[..., 3:]], dim=-1)
    if tcp_centred:
        torch.testing.assert_close(moved, expected, atol=1e-4, rtol=0)
    else:  # absolute base-frame geometry: no such invariance (and the test above can fail)
        assert (moved - expected).abs().max() > 1e-3


def test_tcp_centred_action_range_is_symmetric_about_the_tcp():
    config = LideaConfig(tcp_centred=True, action_range_margin_m=0.0, augment_translation_m=0.0)
    stats = {ACTION: {"min": [0.4, -0.2, 0.0] + [0] * 7, "max": [0.7, 0.2, 0.3] + [0] * 7}}
    config.fit_action_range(stats)
    torch.testing.assert_close(torch.tensor(config.action_xyz_max), torch.tensor([0.3, 0.4, 0.3]))
    torch.testing.assert_close(torch.tensor(config.action_xyz_min), -torch.tensor([0.3, 0.4, 0.3]))


def test_gripper_point_spacing_defaults_to_the_voxel_size_and_thins_the_filled_gripper():
    from lerobot_lidea.policy.processor_lidea import make_filter_and_fill_step

    default = make_filter_and_fill_step(LideaConfig(voxel_size=0.01))
    coarse = make_filter_and_fill_step(LideaConfig(voxel_size=0.01, gripper_point_spacing=0.03))
    assert default.gripper_point_spacing == 0.01 and coarse.gripper_point_spacing == 0.03
    assert len(coarse._template.points(0.05)) < len(default._template.points(0.05)) / 4
    with pytest.raises(ValueError, match="`gripper_point_spacing` must be > 0 m"):
        LideaConfig(gripper_point_spacing=0.0)


def test_unknown_token_positions_are_rejected_by_name():
    with pytest.raises(ValueError, match="`token_positions` must be one of"):
        LideaConfig(token_positions="corner")


def test_binary_gripper_snaps_every_width_to_shut_or_open_and_keeps_the_poses(prepared):
    observation = {k: v for k, v in prepared.batch.items() if k != ACTION}
    plain = prepared.policy().eval()
    binary = prepared.policy(gripper_command_widths=(0.0, 0.085)).eval()
    binary.load_state_dict(plain.state_dict())
    torch.manual_seed(0)
    expected = plain.predict_action_chunk(observation)
    torch.manual_seed(0)
    actual = binary.predict_action_chunk(observation)
    torch.testing.assert_close(actual[..., :-1], expected[..., :-1])
    torch.testing.assert_close(actual[..., -1], torch.where(expected[..., -1] > 0.0425, 0.085, 0.0))
    ensembling = prepared.policy(gripper_command_widths=(0.0, 0.085), temporal_ensemble_mode="avg").eval()
    widths = torch.stack([ensembling.select_action(observation)[:, -1] for _ in range(25)])
    assert bool(((widths == 0.0) | torch.isclose(widths, torch.tensor(0.085))).all())
    with pytest.raises(ValueError, match="`gripper_command_widths` must be None or"):
        LideaConfig(gripper_command_widths=(0.085, 0.0))


def test_weight_average_follows_the_warm_up_decay_is_saved_and_samples_the_actions(prepared, tmp_path):
    policy = prepared.policy(ema_max_decay=0.9999, ema_power=0.75)
    assert set(policy.get_optim_params()) == set(policy.model.parameters())
    start = [p.detach().clone() for p in policy.model.parameters()]
    optimizer = torch.optim.AdamW(policy.get_optim_params(), lr=1e-2)
    loss, _ = policy.forward(prepared.batch)
    loss.backward()
    optimizer.step()
    policy.update()
    decay = 1.0 - 2.0**-0.75  # after update 1
    for before, average, trained in zip(
        start, policy.ema_model.parameters(), policy.model.parameters(), strict=True
    ):
        torch.testing.assert_close(average, decay * before + (1 - decay) * trained)
    assert int(policy.ema_updates) == 1
    moved = sum(float((a - t).abs().sum()) for a, t in zip(policy.ema_model.parameters(), start, strict=True))
    assert moved > 0

    policy.eval().save_pretrained(tmp_path)
    loaded = LideaPolicy.from_pretrained(tmp_path).eval()
    assert int(loaded.ema_updates) == 1
    observation = {k: v for k, v in prepared.batch.items() if k != ACTION}
    with torch.no_grad():
        for p in loaded.model.parameters():  # the trained weights do not sample the actions
            p.add_(torch.randn_like(p))
    torch.manual_seed(3)
    expected = policy.predict_action_chunk(observation)
    torch.manual_seed(3)
    torch.testing.assert_close(loaded.predict_action_chunk(observation), expected)


def test_action_regression_adds_its_weighted_loss_and_trains_the_scene_path(prepared):
    assert prepared.policy().model.action_regressor is None
    policy = prepared.policy(action_regression_weight=2.0)
    torch.manual_seed(5)
    total, info = policy.model.compute_loss(prepared.batch)
    policy.model.action_regressor = None
    torch.manual_seed(5)
    diffusion, _ = policy.model.compute_loss(prepared.batch)
    torch.testing.assert_close(
        total.mean(), diffusion.mean() + 2.0 * info["loss_action_regression"], rtol=0, atol=1e-6
    )
    policy = prepared.policy(action_regression_weight=2.0, augment_translation_m=0, augment_rotation_deg=0)
    loss, info = policy.forward(prepared.batch)
    loss.backward()
    assert info["loss_action_regression"] > 0
    assert policy.model.action_regressor[0].weight.grad.abs().sum() > 0
    assert policy.model.cloud_encoder.stem[0].weight.grad.abs().sum() > 0


def test_regression_inference_executes_the_regressors_chunk_without_sampling(prepared):
    policy = prepared.policy(action_regression_weight=1.0, action_inference="regression").eval()
    observation = {k: v for k, v in prepared.batch.items() if k != ACTION}
    noise_shape = (len(observation[contract.STATE_KEY]), policy.config.chunk_size, 10)
    first = policy.predict_action_chunk(observation, noise=torch.randn(noise_shape))
    torch.testing.assert_close(
        policy.predict_action_chunk(observation, noise=torch.randn(noise_shape)), first
    )
    with torch.no_grad():
        policy.model.action_regressor[-1].bias.add_(0.05)  # the regressor's chunk is what is executed
    assert not torch.allclose(policy.predict_action_chunk(observation), first)
    policy.config.action_inference = "diffusion"
    sampled = policy.predict_action_chunk(observation, noise=torch.randn(noise_shape))
    assert not torch.allclose(
        policy.predict_action_chunk(observation, noise=torch.randn(noise_shape)), sampled
    )


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"ema_max_decay": 1.0}, "`ema_max_decay` must be None or in"),
        ({"ema_power": 0.0}, "`ema_power` must be > 0"),
        ({"action_regression_weight": -1.0}, "`action_regression_weight` must be >= 0"),
        ({"action_inference": "mean"}, "`action_inference` must be 'diffusion' or 'regression'"),
        ({"action_inference": "regression"}, "needs `action_regression_weight` > 0"),
    ],
)
def test_bad_weight_average_or_regression_settings_are_rejected_by_name(changes, message):
    with pytest.raises(ValueError, match=message):
        LideaConfig(**changes)
