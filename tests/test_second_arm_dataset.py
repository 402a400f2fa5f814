"""Datasets of an arm that is not the Rizon 4: the contract names the arm's joints (6 for the generic arm).

A tiny LeRobot recording of the generic 6-DoF arm (``lerobot_lidea/assets/generic6_parallel_gripper.urdf``)
in the raw arm layout goes through ``lidea-convert robot --urdf=<its URDF>``; the written dataset names the
URDF's joints in ``meta/info.json`` and passes ``lidea-validate-dataset``. The Rizon 4 default is unchanged.
"""

import json
from pathlib import Path

import numpy as np
import pytest
from fixtures_datasets import (
    RECORDING_REPO,
    assert_contract_valid,
    read_episodes,
    write_arm_recording,
    write_human_rgbd,
)
from lerobot.datasets.aggregate import aggregate_datasets

from lerobot_lidea.convert.cli import main
from lerobot_lidea.convert.dataset_job import output_features
from lerobot_lidea.convert.sources.base import OutputKind
from lerobot_lidea.dataset import contract
from lerobot_lidea.dataset.validate import _expected_features, check_features
from lerobot_lidea.geometry.fill import robot_joint_vector
from lerobot_lidea.geometry.robot_filter import RobotFilter
from lerobot_lidea.geometry.robot_model import (
    FINGER_JOINT,
    default_urdf_path,
    robot_model,
    robotiq_knuckle_angle,
)
from lerobot_lidea.geometry.rotations import pose_to_tcp_vector

ARM_URDF = Path(__file__).resolve().parents[1] / "lerobot_lidea" / "assets" / "generic6_parallel_gripper.urdf"
ARM_JOINTS = ["shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3"]
REPO = "local/generic6"
HEIGHT, WIDTH = 48, 64


def write_generic6_recording(root: Path) -> dict:
    """One 3-frame episode in the generic arm's raw layout (its 6 joints; joint-mode actions)."""
    start = [0.3, 0.6, 1.2, 0.9, 0.4, -0.5]
    return write_arm_recording(root, 3, WIDTH, HEIGHT, ARM_URDF, start, robot_type="generic6")


def test_converted_dataset_names_the_arms_joints_and_validates(tmp_path):
    recording = write_generic6_recording(tmp_path / "recording")
    root = tmp_path / "out"
    main(
        [
            "robot",
            f"--src={tmp_path / 'recording'}",
            f"--src_repo_id={RECORDING_REPO}",
            f"--urdf={ARM_URDF}",
            f"--root={root}",
            f"--repo_id={REPO}",
            f"--image_height={HEIGHT}",
            f"--image_width={WIDTH}",
        ]
    )
    feature = json.loads((root / "meta" / "info.json").read_text())["features"][contract.JOINTS_KEY]
    assert feature["names"] == ARM_JOINTS and feature["shape"] == [6]
    assert_contract_valid(root, REPO)
    [episode] = read_episodes(root, REPO)
    arm = robot_model(ARM_URDF)
    joints, widths = recording["joints"], recording["widths"]
    np.testing.assert_allclose(episode[contract.JOINTS_KEY], joints[:3], atol=1e-6)
    expected_action = [pose_to_tcp_vector(arm.tcp_pose(joints[t + 1]), widths[t + 1]) for t in range(3)]
    np.testing.assert_allclose(episode[contract.ACTION_KEY], expected_action, atol=1e-5)  # the arm's FK


def test_human_demos_for_the_arm_merge_with_its_robot_demos(tmp_path):
    """``--urdf`` on a human converter names the arm's joints (zeros in human frames), so LeRobot's
    aggregate_datasets merges the human and robot demos for mixed training."""
    write_generic6_recording(tmp_path / "recording")
    robot, human, mixed = tmp_path / "robot", tmp_path / "human", tmp_path / "mixed"
    size = [f"--image_height={HEIGHT}", f"--image_width={WIDTH}", f"--urdf={ARM_URDF}"]
    main(
        ["robot", f"--src={tmp_path / 'recording'}", f"--src_repo_id={RECORDING_REPO}", f"--root={robot}"]
        + [f"--repo_id={REPO}", *size]
    )
    write_human_rgbd(tmp_path / "human_src")
    main(["human-rgbd", f"--src={tmp_path / 'human_src'}", f"--root={human}", "--repo_id=local/human", *size])
    feature = json.loads((human / "meta" / "info.json").read_text())["features"][contract.JOINTS_KEY]
    assert feature["names"] == ARM_JOINTS and feature["shape"] == [6]
    assert_contract_valid(human, "local/human")
    np.testing.assert_array_equal(read_episodes(human, "local/human")[0][contract.JOINTS_KEY], 0.0)
    aggregate_datasets([REPO, "local/human"], "local/mixed", roots=[robot, human], aggr_root=mixed)
    assert_contract_valid(mixed, "local/mixed")


def test_validation_reads_the_joints_from_the_dataset():
    features = contract.demo_features(HEIGHT, WIDTH, joint_names=ARM_JOINTS)
    assert check_features(features, _expected_features(features, contract.DEFAULT_CAMERA, None)) == []
    features[contract.JOINTS_KEY] = {**features[contract.JOINTS_KEY], "names": ARM_JOINTS[:5]}
    found = {(v.check, v.key) for v in check_features(features, _expected_features(features, "front", None))}
    assert found == {("feature shape", contract.JOINTS_KEY)}  # 5 names for 6 values
    features[contract.JOINTS_KEY] = {**features[contract.JOINTS_KEY], "names": ["a"] * 6}
    found = {(v.check, v.key) for v in check_features(features, _expected_features(features, "front", None))}
    assert ("feature names", contract.JOINTS_KEY) in found
    with pytest.raises(ValueError, match="joint_names must be distinct names"):
        contract.demo_features(joint_names=["a", "a"])


def test_the_rizon4_default_keeps_its_seven_joints():
    for features in (contract.demo_features(), output_features(OutputKind.ROBOT_DEMO, HEIGHT, WIDTH, False)):
        assert features[contract.JOINTS_KEY]["names"] == [f"joint{i}" for i in range(1, 8)]
        assert features[contract.JOINTS_KEY]["shape"] == (7,)
    assert robot_model().joint_names == contract.JOINT_NAMES and robot_model().num_joints == 7
    assert robot_model(ARM_URDF).joint_names == ARM_JOINTS and robot_model(ARM_URDF).num_joints == 6


def test_robot_filter_maps_the_width_with_the_robot_model(tmp_path):
    """Prismatic fingers: width / 2 (as before); a revolute finger joint: the 2F-85 knuckle angle."""
    q = np.zeros(7)
    rizon = RobotFilter.from_urdf(default_urdf_path())
    vector = robot_joint_vector(rizon, q, 0.05)
    assert vector[rizon.joint_names.index(FINGER_JOINT)] == 0.05 / 2
    revolute = tmp_path / "revolute.urdf"
    finger = '<joint name="finger_joint" type="prismatic">'
    text = default_urdf_path().read_text()
    revolute.write_text(text.replace(finger, finger.replace("prismatic", "revolute")))
    knuckle = RobotFilter.from_urdf(revolute)
    vector = robot_joint_vector(knuckle, q, 0.05)
    assert vector[knuckle.joint_names.index(FINGER_JOINT)] == robotiq_knuckle_angle(0.05)


def test_a_contract_recording_of_another_arm_needs_its_urdf(tmp_path, capsys):
    """Passing a converted 6-DoF dataset through the Rizon 4's converter names the mismatch."""
    write_generic6_recording(tmp_path / "recording")
    size = [f"--image_height={HEIGHT}", f"--image_width={WIDTH}"]
    src = [f"--src={tmp_path / 'recording'}", f"--src_repo_id={RECORDING_REPO}"]
    main(["robot", *src, f"--urdf={ARM_URDF}", f"--root={tmp_path / 'out'}", f"--repo_id={REPO}", *size])
    with pytest.raises(SystemExit):
        main(
            ["robot", f"--src={tmp_path / 'out'}", f"--src_repo_id={REPO}", f"--root={tmp_path / 'again'}"]
            + ["--repo_id=local/again", "--strict=true", *size]
        )
    assert f"names the joints {ARM_JOINTS}" in capsys.readouterr().err
    assert not (tmp_path / "again" / "meta" / "info.json").exists()
