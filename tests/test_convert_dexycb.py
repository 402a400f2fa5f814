"""DexYCB -> human demos: values (keypoints on the right pixels, widths, metres), bad inputs, --strict."""

import json

import numpy as np
import pytest
from fixtures_datasets import (
    DEXYCB_SERIALS,
    MARKER_RGB,
    assert_contract_valid,
    hand_box_mask,
    project,
    read_episodes,
    write_dexycb,
)

from lerobot_lidea.convert.cli import main
from lerobot_lidea.dataset import contract
from lerobot_lidea.dataset.contract import GRIPPER_STROKE_M
from lerobot_lidea.geometry.hand_fit import DEFAULT_TIP_BIAS_M

REPO = "local/test"


def convert(src, root, *options):
    main(["dexycb", f"--src={src}", f"--root={root}", f"--repo_id={REPO}", *options])


@pytest.fixture(scope="module")
def dexycb(tmp_path_factory):
    base = tmp_path_factory.mktemp("dexycb")
    truth = write_dexycb(base / "src")
    return base, truth


def test_native_size_values(dexycb):
    base, truth = dexycb
    root = base / "native"
    convert(base / "src", root, "--image_height=480", "--image_width=640", f"--cameras=[{DEXYCB_SERIALS[0]}]")
    assert_contract_valid(root, REPO)
    [episode] = read_episodes(root, REPO)
    key = next(k for k in truth.keypoints_cam if k.endswith(DEXYCB_SERIALS[0]))
    expected = np.stack(truth.keypoints_cam[key])  # frames 3 and 6 (frame 0 has no hand)
    keypoints = episode[contract.HAND_KEYPOINTS_KEY].reshape(-1, 21, 3)
    np.testing.assert_allclose(keypoints, expected, atol=1e-6)  # camera frame, metres
    K = episode[contract.intrinsics_key()][0].reshape(3, 3)
    np.testing.assert_allclose(K, truth.K[key], rtol=1e-6)
    np.testing.assert_allclose(
        episode[contract.extrinsics_key()].reshape(-1, 4, 4), np.eye(4)[None].repeat(2, 0)
    )
    for t in range(2):
        u, v = np.round(project(keypoints[t, 8:9], K)[0]).astype(int)
        np.testing.assert_allclose(episode[contract.rgb_key()][t][v, u] * 255, MARKER_RGB, atol=12)
        mask = episode[contract.hand_mask_key()][t][..., 0] > 0.5
        np.testing.assert_array_equal(mask, hand_box_mask(expected[t], truth.K[key], 640, 480))
        depth_mm = episode[contract.depth_key()][t][..., 0]
        np.testing.assert_allclose(depth_mm, np.round(np.median(expected[t][:, 2]) * 1000), atol=0.5)
    state = episode[contract.STATE_KEY]
    tips_distance = np.linalg.norm(expected[:, 8] - expected[:, 4], axis=1)  # 0.004 and 0.12 m
    np.testing.assert_allclose(
        state[:, 9], np.clip(tips_distance - DEFAULT_TIP_BIAS_M, 0, GRIPPER_STROKE_M), atol=1e-6
    )
    assert state[0, 9] == 0.0 and state[1, 9] == pytest.approx(GRIPPER_STROKE_M)  # both clamps reached
    np.testing.assert_allclose(state[:, :3], (expected[:, 8] + expected[:, 4]) / 2, atol=1e-6)
    action = episode[contract.ACTION_KEY]
    np.testing.assert_allclose(action[0], state[1])  # human action = next frame's virtual-gripper state
    np.testing.assert_allclose(action[-1], state[-1])
    assert episode["task"] == ["pick up the mug"] * 2
    np.testing.assert_array_equal(episode[contract.EMBODIMENT_KEY], 1.0)
    np.testing.assert_array_equal(episode[contract.JOINTS_KEY], 0.0)
    summary = json.loads((root / "meta" / "lidea_conversion.json").read_text())
    [missing] = summary["skipped"]
    assert missing["frame"] == "000000" and missing["field"] == "joint_3d"
    assert missing["path"].endswith("labels_000000.npz")
    np.testing.assert_allclose(episode["timestamp"], [0.0, 0.1], atol=1e-6)


def test_resized_world_frame(dexycb):
    base, truth = dexycb
    root = base / "world"
    convert(base / "src", root, "--image_height=48", "--image_width=64", "--base_frame=world")
    episodes = read_episodes(root, REPO)
    assert len(episodes) == 2
    for episode, key in zip(episodes, sorted(truth.keypoints_cam), strict=True):
        T_world_cam = truth.T_world_cam[key]
        np.testing.assert_allclose(
            episode[contract.extrinsics_key()][0].reshape(4, 4), T_world_cam, atol=1e-6
        )
        keypoints_world = episode[contract.HAND_KEYPOINTS_KEY].reshape(-1, 21, 3)
        keypoints_cam = np.stack(truth.keypoints_cam[key])
        np.testing.assert_allclose(
            keypoints_world, keypoints_cam @ T_world_cam[:3, :3].T + T_world_cam[:3, 3], atol=1e-5
        )
        # Resized by 0.1: pixel centres map as u' + 0.5 = 0.1 (u + 0.5).
        K = episode[contract.intrinsics_key()][0].reshape(3, 3)
        expected_uv = (project(keypoints_cam.reshape(-1, 3), truth.K[key]) + 0.5) * 0.1 - 0.5
        np.testing.assert_allclose(project(keypoints_cam.reshape(-1, 3), K), expected_uv, atol=1e-3)


def test_bad_inputs_are_named_and_skipped(tmp_path, capsys):
    import cv2

    src = tmp_path / "src"
    write_dexycb(src, num_sequences=2)
    seq_a, seq_b = sorted(p.parent for p in src.glob("*/*/meta.yml"))
    cam0, cam1 = DEXYCB_SERIALS
    labels = dict(np.load(seq_a / cam0 / "labels_000006.npz"))
    labels["joint_3d"][0, 5, 1] = np.nan
    np.savez(seq_a / cam0 / "labels_000006.npz", **labels)
    cv2.imwrite(str(seq_a / cam1 / "color_000003.jpg"), np.zeros((240, 320, 3), np.uint8))
    (seq_a / cam1 / "labels_000006.npz").write_bytes(b"truncated")
    for depth_path in (seq_b / cam0).glob("aligned_depth_to_color_*.png"):  # depth written at 0.25 mm units
        depth = cv2.imread(str(depth_path), cv2.IMREAD_UNCHANGED)
        cv2.imwrite(str(depth_path), depth * 4)
    (seq_b / cam1 / "color_000003.jpg").unlink()
    (seq_b / "999999999999").mkdir()  # a camera folder meta.yml does not list
    root = tmp_path / "out"
    convert(src, root, "--image_height=48", "--image_width=64", "--min_frames=1")
    report = capsys.readouterr().out
    expected = [
        (f"{cam0}/labels_000006.npz", "joint_3d: contains NaN"),
        (f"{cam1}/color_000003.jpg", "rgb: image size (H, W) = (240, 320) differs from the calibrated size"),
        (f"{cam1}/labels_000006.npz", "labels: unreadable .npz"),
        (f"{cam0}/aligned_depth_to_color_000003.png", "depth scale: depth at the hand keypoints is 4"),
        (f"{cam1}/color_000003.jpg", "rgb: file is missing"),
        ("meta.yml", "serials: unknown camera id 999999999999"),
    ]
    for path, message in expected:
        assert any(path in line and message in line for line in report.splitlines()), (path, message, report)
    episodes = read_episodes(root, REPO)
    assert [len(e["frame_index"]) for e in episodes] == [1, 1]  # seq A cam 0 frame 3, seq B cam 1 frame 6
    assert_contract_valid(root, REPO)


def test_strict_stops_at_first_bad_input(tmp_path):
    src = tmp_path / "src"
    write_dexycb(src)
    root = tmp_path / "out"
    with pytest.raises(SystemExit, match=r"labels_000000\.npz: joint_3d: no hand annotated"):
        convert(src, root, "--image_height=48", "--image_width=64", "--strict=true")
    assert not root.exists()


def test_unknown_camera_option(tmp_path):
    src = tmp_path / "src"
    write_dexycb(src, num_frames=1)
    with pytest.raises(SystemExit, match=r"cameras: unknown camera ids \['nope'\]"):
        convert(src, tmp_path / "out", "--cameras=[nope]")


def test_a_skipped_frame_inside_a_sequence_splits_the_episode_instead_of_shifting_timestamps(tmp_path):
    src = tmp_path / "src"
    write_dexycb(src, num_frames=10, missing_hand_frames=(3,), apertures=(0.05,) * 10)  # kept: 0, 3, 6, 9
    root = tmp_path / "out"
    convert(src, root, "--image_height=48", "--image_width=64", f"--cameras=[{DEXYCB_SERIALS[0]}]")
    [episode] = read_episodes(root, REPO)  # frames 6 and 9; frame 0 alone is shorter than --min_frames
    np.testing.assert_allclose(episode["timestamp"], [0.0, 0.1], atol=1e-6)
    summary = json.loads((root / "meta" / "lidea_conversion.json").read_text())
    reasons = [item.get("reason", "") for item in summary["skipped"]]
    assert any("continuous part of 1 frame(s)" in reason for reason in reasons), summary
