"""The sim backend through LeRobot's CLIs: lerobot-record → lidea-convert robot → validation, replay, rollout.

One recording, made by the ``lerobot-record`` entry point from command-line flags only, serves all the tests.
"""

import sys
from pathlib import Path

import draccus
import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.scripts import lerobot_record
from lerobot.scripts.lerobot_record import RecordConfig
from lerobot.scripts.lerobot_replay import DatasetReplayConfig, ReplayConfig, replay

import lerobot_policy_lidea  # noqa: F401  (registers the plugin, as LeRobot's discovery does)
from lerobot_lidea.convert.cli import convert
from lerobot_lidea.convert.sources.lerobot_robot import RobotRecordingConfig
from lerobot_lidea.dataset import contract
from lerobot_lidea.dataset.validate import summarise, validate_dataset
from lerobot_lidea.processors.raw_arm_observation import RawArmObservationStep
from lerobot_lidea.robot.cameras import SimD415CameraConfig
from lerobot_lidea.robot.config_flexiv_rizon4 import FlexivRizon4Config
from lerobot_lidea.robot.features import RAW_STATE_NAMES, TCP_ACTION_NAMES
from lerobot_lidea.robot.flexiv_rizon4 import FlexivRizon4

RAW_REPO, CONTRACT_REPO = "local/flexiv_sim_raw", "local/flexiv_sim_contract"
HEIGHT, WIDTH = 48, 64
TINY_PRESET = Path(__file__).resolve().parents[1] / "configs" / "lidea_tiny.yaml"


def sim_robot_config(root: Path) -> FlexivRizon4Config:
    camera = SimD415CameraConfig(width=WIDTH, height=HEIGHT, fps=contract.DEFAULT_FPS)
    return FlexivRizon4Config(backend="sim", cameras={"front": camera}, calibration_dir=root / "calibration")


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("flexiv_sim")
    cameras = f"{{front: {{type: lidea_sim_d415, width: {WIDTH}, height: {HEIGHT}, fps: 10}}}}"
    argv = [
        "lerobot-record",
        "--robot.type=flexiv_rizon4",
        "--robot.backend=sim",
        f"--robot.cameras={cameras}",
        f"--robot.calibration_dir={root / 'calibration'}",
        "--teleop.type=flexiv_waypoints",
        f"--teleop.calibration_dir={root / 'calibration'}",
        f"--dataset.repo_id={RAW_REPO}",
        f"--dataset.root={root / 'raw'}",
        "--dataset.single_task=move above the cubes",
        "--dataset.num_episodes=2",
        "--dataset.episode_time_s=1.5",
        "--dataset.reset_time_s=0.2",
        "--dataset.video=false",
        "--dataset.push_to_hub=false",
        "--play_sounds=false",
    ]
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(sys, "argv", argv)
        lerobot_record.main()  # the console script: plugin discovery, then draccus parsing of the flags
    return root


def test_record_cli_stores_the_raw_features_of_the_robot(recording):
    dataset = LeRobotDataset(RAW_REPO, root=recording / "raw")
    assert dataset.meta.robot_type == "flexiv_rizon4" and dataset.num_episodes == 2
    features = dataset.meta.features
    assert features["observation.state"]["names"] == RAW_STATE_NAMES
    assert features["action"]["names"] == TCP_ACTION_NAMES
    assert features["observation.images.front_depth"]["info"]["is_depth_map"]
    frame = dataset[0]
    depth_mm = frame["observation.images.front_depth"]
    valid = depth_mm[depth_mm > 0]
    assert depth_mm.shape == (1, HEIGHT, WIDTH) and 500 < float(valid.median()) < 2000  # the table, in mm
    state = frame["observation.state"].numpy()
    T_base_cam = state[RAW_STATE_NAMES.index("front.T_base_cam0.pos") :][:16].reshape(4, 4)
    assert np.allclose(T_base_cam[3], [0, 0, 0, 1]) and np.linalg.norm(T_base_cam[:3, 3]) > 0.5


@pytest.fixture(scope="module")
def converted(recording) -> Path:
    """The recording post-processed to the data contract by ``lidea-convert robot``."""
    summary = convert(
        RobotRecordingConfig(
            src=recording / "raw",
            src_repo_id=RAW_REPO,
            repo_id=CONTRACT_REPO,
            root=recording / "contract",
            image_height=HEIGHT,
            image_width=WIDTH,
            min_frames=1,
        )
    )
    assert summary.complete and summary.episodes == 2
    return recording / "contract"


def test_converted_recording_passes_lidea_validate_dataset(converted):
    violations = validate_dataset(CONTRACT_REPO, converted)
    assert not violations, summarise(violations, 10)


def test_replay_sends_the_recorded_targets(recording, monkeypatch):
    sent: list[dict] = []
    original = FlexivRizon4.send_action

    def spy(self, action):
        sent.append(original(self, action))
        return sent[-1]

    monkeypatch.setattr(FlexivRizon4, "send_action", spy)
    config = ReplayConfig(
        robot=sim_robot_config(recording),
        dataset=DatasetReplayConfig(repo_id=RAW_REPO, episode=0, root=recording / "raw"),
        play_sounds=False,
    )
    replay(config)
    recorded = LeRobotDataset(RAW_REPO, root=recording / "raw", episodes=[0]).select_columns("action")
    expected = np.stack([recorded[i]["action"].numpy() for i in range(len(recorded))])
    replayed = np.array([[command[name] for name in TCP_ACTION_NAMES] for command in sent])
    # Episode 0 starts at home, as the replay does, and the waypoint operator moves 1 cm per step (within the
    # safety limits): the recorded targets pass unchanged.
    assert replayed.shape == expected.shape and np.allclose(replayed, expected, atol=1e-5)


def test_backend_sim_alone_gives_the_simulated_d415():
    config = draccus.parse(
        RecordConfig,
        args=[
            "--robot.type=flexiv_rizon4",
            "--robot.backend=sim",
            "--teleop.type=flexiv_waypoints",
            "--dataset.repo_id=local/x",
            "--dataset.single_task=t",
        ],
    )
    camera = config.robot.cameras["front"]
    assert isinstance(camera, SimD415CameraConfig)
    assert (camera.width, camera.height, camera.fps) == (640, 480, 10)


def test_a_lidea_policy_runs_through_lerobot_rollout(recording, converted, monkeypatch):
    pytest.importorskip("lerobot_lidea.policy.modeling_lidea")
    from lerobot.configs.train import TrainPipelineConfig
    from lerobot.policies.factory import make_policy, make_pre_post_processors
    from lerobot.rollout import RolloutConfig
    from lerobot.scripts.lerobot_rollout import rollout

    train = draccus.parse(
        TrainPipelineConfig,
        str(TINY_PRESET),
        args=[
            f"--dataset.repo_id={CONTRACT_REPO}",
            f"--dataset.root={converted}",
            "--policy.device=cpu",
            "--policy.voxel_size=0.02",
            "--policy.n_action_steps=4",
        ],
    )
    meta = LeRobotDataset(CONTRACT_REPO, root=converted).meta
    policy = make_policy(train.policy, ds_meta=meta)  # untrained: its actions exercise the safety filter too
    preprocessor, postprocessor = make_pre_post_processors(train.policy, dataset_stats=meta.stats)
    assert any(isinstance(step, RawArmObservationStep) for step in preprocessor.steps), (
        "make_lidea_pre_post_processors must include the lidea_raw_arm_observation step (after "
        "to_batch_processor) for live robot observations, see docs/flexiv.md §1"
    )
    checkpoint = recording / "policy"
    for part in (policy, preprocessor, postprocessor):
        part.save_pretrained(checkpoint)
    train.policy.pretrained_path = checkpoint

    calls = []
    original = FlexivRizon4.send_action
    monkeypatch.setattr(FlexivRizon4, "send_action", lambda self, a: calls.append(a) or original(self, a))
    rollout(
        RolloutConfig(
            robot=sim_robot_config(recording),
            policy=train.policy,
            fps=contract.DEFAULT_FPS,
            duration=2,
            device="cpu",
            play_sounds=False,
            return_to_initial_position=False,
        )
    )
    assert calls, "the policy sent no action"
    assert set(calls[0]) == set(TCP_ACTION_NAMES)
