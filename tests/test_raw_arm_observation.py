"""The raw arm feature layout (the Flexiv's by default) and the step mapping it onto the contract."""

import json

import numpy as np
import pytest
import torch
from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.configs.types import FeatureType
from lerobot.processor import PolicyProcessorPipeline

import lerobot_lidea.processors  # noqa: F401  (registers the lidea_* steps)
from lerobot_lidea.dataset import contract
from lerobot_lidea.dataset.raw_arm_layout import TCP_NAMES, raw_state_names, split_raw_state
from lerobot_lidea.processors.raw_arm_observation import LegacyFlexivRawObservationStep, RawArmObservationStep
from lerobot_lidea.robot.features import RAW_STATE_NAMES
from lerobot_lidea.robot.features import raw_state_names as flexiv_raw_state_names


def raw_state(batch: int = 2) -> torch.Tensor:
    return torch.arange(batch * len(RAW_STATE_NAMES), dtype=torch.float32).reshape(batch, -1)


def test_raw_layout_is_tcp_joints_then_calibration_and_every_name_ends_in_pos():
    assert len(RAW_STATE_NAMES) == 10 + 7 + 9 + 16 and all(n.endswith(".pos") for n in RAW_STATE_NAMES)
    assert [n.removesuffix(".pos") for n in TCP_NAMES] == contract.STATE_NAMES
    assert flexiv_raw_state_names(["front", "side"])[-1] == "side.T_base_cam15.pos"
    assert raw_state_names(contract.JOINT_NAMES, [contract.DEFAULT_CAMERA]) == RAW_STATE_NAMES


def test_split_raw_state_by_name_for_numpy_and_torch():
    state = raw_state()
    parts = split_raw_state(state, RAW_STATE_NAMES, contract.JOINT_NAMES)
    assert parts[contract.STATE_KEY].shape == (2, 10) and torch.equal(
        parts[contract.STATE_KEY][0], state[0, :10]
    )
    assert torch.equal(parts[contract.JOINTS_KEY][1], state[1, 10:17])
    assert torch.equal(parts[contract.extrinsics_key("front")][0], state[0, 26:42])
    shuffled = list(reversed(RAW_STATE_NAMES))
    numpy_parts = split_raw_state(state.numpy()[:, ::-1], shuffled, contract.JOINT_NAMES)
    assert np.array_equal(numpy_parts[contract.intrinsics_key("front")], state.numpy()[:, 17:26])
    with pytest.raises(ValueError, match="raw state has 41 values"):
        split_raw_state(state[:, :-1], RAW_STATE_NAMES, contract.JOINT_NAMES)
    with pytest.raises(ValueError, match=r"lack \['joint8.pos'\]"):
        split_raw_state(state, RAW_STATE_NAMES, [*contract.JOINT_NAMES, "joint8"])


def test_step_turns_a_live_observation_into_contract_keys():
    rgb = torch.rand(2, 3, 48, 64)
    depth = torch.full((2, 1, 48, 64), 812, dtype=torch.uint16)
    observation = {
        contract.STATE_KEY: raw_state(),
        contract.rgb_key(): rgb,
        contract.depth_key(): depth,
    }
    out = RawArmObservationStep().observation(dict(observation))
    assert out[contract.STATE_KEY].shape == (2, 10) and out[contract.JOINTS_KEY].shape == (2, 7)
    assert out[contract.intrinsics_key()].shape == (2, 9) and out[contract.extrinsics_key()].shape == (2, 16)
    assert (
        out[contract.depth_key()].dtype == torch.float32 and float(out[contract.depth_key()].max()) == 812.0
    )
    assert torch.all(out[contract.EMBODIMENT_KEY] == 0) and out[contract.EMBODIMENT_KEY].shape == (2, 1)
    assert out[contract.HAND_KEYPOINTS_KEY].shape == (2, 63)
    assert out[contract.hand_mask_key()].shape == (2, 1, 48, 64) and not out[contract.hand_mask_key()].any()


def test_step_passes_contract_observations_through_and_rejects_unknown_layouts():
    step = RawArmObservationStep()
    contract_obs = {contract.STATE_KEY: torch.zeros(2, 10), contract.JOINTS_KEY: torch.zeros(2, 7)}
    assert step.observation(dict(contract_obs)).keys() == contract_obs.keys()
    with pytest.raises(ValueError, match="expected the 10-D contract TCP vector or the 42-D raw"):
        step.observation({contract.STATE_KEY: torch.zeros(2, 13)})


def test_step_features_and_config_round_trip():
    step = RawArmObservationStep()
    features = {
        PipelineFeatureType.OBSERVATION: {
            contract.STATE_KEY: PolicyFeature(type=FeatureType.STATE, shape=(42,)),
            contract.rgb_key(): PolicyFeature(type=FeatureType.VISUAL, shape=(3, 48, 64)),
        }
    }
    out = step.transform_features(features)[PipelineFeatureType.OBSERVATION]
    assert out[contract.STATE_KEY].shape == (10,) and out[contract.extrinsics_key()].shape == (16,)
    assert out[contract.hand_mask_key()].shape == (1, 48, 64)
    assert out[contract.JOINTS_KEY].shape == (7,)
    assert RawArmObservationStep(**step.get_config()).raw_state_names == RAW_STATE_NAMES


def test_step_layout_follows_the_joint_names():
    step = RawArmObservationStep(joint_names=["a", "b"])
    assert step.raw_state_names == raw_state_names(["a", "b"], ["front"]) and len(step.raw_state_names) == 37
    state = torch.arange(37.0)
    out = step.observation({contract.STATE_KEY: state})
    assert torch.equal(out[contract.JOINTS_KEY], state[10:12])
    features = {
        PipelineFeatureType.OBSERVATION: {contract.STATE_KEY: PolicyFeature(FeatureType.STATE, (37,))}
    }
    assert step.transform_features(features)[PipelineFeatureType.OBSERVATION][contract.JOINTS_KEY].shape == (
        2,
    )


def test_a_pipeline_saved_with_the_old_flexiv_step_still_loads(tmp_path):
    """Checkpoints written before the step was generic name ``lidea_flexiv_raw_observation``."""
    saved = {
        "name": "policy_preprocessor",
        "steps": [
            {
                "registry_name": "lidea_flexiv_raw_observation",
                "config": {"camera": "front", "raw_state_names": RAW_STATE_NAMES},
            }
        ],
    }
    (tmp_path / "policy_preprocessor.json").write_text(json.dumps(saved))
    pipeline = PolicyProcessorPipeline.from_pretrained(tmp_path, config_filename="policy_preprocessor.json")
    (step,) = pipeline.steps
    assert isinstance(step, LegacyFlexivRawObservationStep) and step.joint_names == contract.JOINT_NAMES
    out = step.observation({contract.STATE_KEY: raw_state()})
    assert torch.equal(out[contract.JOINTS_KEY], raw_state()[:, 10:17])
