"""Own RealSense human recordings (POEM keypoints, Grounded-SAM2 masks) and Flexiv robot recordings."""

import json

import numpy as np
from fixtures_datasets import (
    RECORDING_REPO,
    assert_contract_valid,
    camera_pose_in_world,
    hand_box_mask,
    read_episodes,
    write_arm_recording,
    write_human_rgbd,
)

from lerobot_lidea.convert.cli import convert, main
from lerobot_lidea.convert.sources.human_rgbd import HumanRGBDConfig
from lerobot_lidea.dataset import contract
from lerobot_lidea.geometry.robot_model import robot_model
from lerobot_lidea.geometry.rotations import pose_to_tcp_vector

REPO = "local/test"


def test_human_rgbd(tmp_path):
    truth = write_human_rgbd(tmp_path / "src")
    config = HumanRGBDConfig(
        src=tmp_path / "src", root=tmp_path / "out", repo_id=REPO, image_height=48, image_width=64
    )
    assert convert(config).skipped == []
    assert_contract_valid(tmp_path / "out", REPO)
    episodes = read_episodes(tmp_path / "out", REPO)
    for episode, name in zip(episodes, ("play_000", "play_001"), strict=True):
        T_base_cam = truth.T_world_cam[name]  # play_000 carries a robot calibration, play_001 none
        np.testing.assert_allclose(episode[contract.extrinsics_key()][0].reshape(4, 4), T_base_cam, atol=1e-6)
        keypoints_cam = np.stack(truth.keypoints_cam[name])  # frames 0 and 3 of 30 fps
        expected = keypoints_cam @ T_base_cam[:3, :3].T + T_base_cam[:3, 3]
        np.testing.assert_allclose(
            episode[contract.HAND_KEYPOINTS_KEY].reshape(-1, 21, 3), expected, atol=1e-5
        )
        for t, mask in enumerate(episode[contract.hand_mask_key()][..., 0] > 0.5):
            # Only the "hand" instance / annotation: the tracked "cup" in the corner is not part of it.
            np.testing.assert_array_equal(mask, hand_box_mask(keypoints_cam[t], truth.K[name], 64, 48))
        depth_mm = episode[contract.depth_key()][..., 0]
        np.testing.assert_allclose(
            depth_mm[:, 10, 10], np.median(keypoints_cam[..., 2], axis=1) * 1000, atol=1
        )
        assert episode["task"][0] == truth.tasks[name]


def test_flexiv_recording_post_processing(tmp_path):
    recording = write_arm_recording(tmp_path / "recording")
    calibration = tmp_path / "rizon4.json"
    T_calibrated = camera_pose_in_world(2)
    calibration.write_text(
        json.dumps({"cameras": {"front": {"T_base_cam": T_calibrated.reshape(-1).tolist()}}})
    )
    root = tmp_path / "out"
    main(
        [
            "robot",
            f"--src={tmp_path / 'recording'}",
            f"--src_repo_id={RECORDING_REPO}",
            f"--calibration={calibration}",
            f"--root={root}",
            f"--repo_id={REPO}",
            "--image_height=48",
            "--image_width=64",
        ]
    )
    assert_contract_valid(root, REPO)
    [episode] = read_episodes(root, REPO)
    kinematics = robot_model()
    joints, widths = recording["joints"], recording["widths"]
    expected_state = [pose_to_tcp_vector(kinematics.tcp_pose(joints[t]), widths[t]) for t in range(4)]
    expected_action = [
        pose_to_tcp_vector(kinematics.tcp_pose(joints[t + 1]), widths[t + 1]) for t in range(4)
    ]
    np.testing.assert_allclose(episode[contract.STATE_KEY], expected_state, atol=1e-5)
    np.testing.assert_allclose(episode[contract.ACTION_KEY], expected_action, atol=1e-5)  # joint mode -> TCP
    np.testing.assert_allclose(episode[contract.JOINTS_KEY], joints[:4], atol=1e-6)
    np.testing.assert_allclose(episode[contract.extrinsics_key()][0].reshape(4, 4), T_calibrated, atol=1e-6)
    np.testing.assert_allclose(episode[contract.intrinsics_key()][0].reshape(3, 3), recording["K"], rtol=1e-6)
    np.testing.assert_array_equal(episode[contract.EMBODIMENT_KEY], 0.0)
    np.testing.assert_array_equal(episode[contract.HAND_KEYPOINTS_KEY], 0.0)
    np.testing.assert_allclose(episode[contract.depth_key()][:, 0, 0, 0], [800, 801, 802, 803])
    assert episode["task"] == ["stack the cubes"] * 4
