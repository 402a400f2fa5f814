"""lidea-validate-dataset passes the contract fixture and names each kind of violation on corrupted copies."""

import numpy as np
import PIL.Image
import pytest
from contract_fixtures import FIXTURE_HEIGHT, FIXTURE_WIDTH, demo_frame, make_demo_dataset
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_lidea.dataset import contract
from lerobot_lidea.dataset.validate import ValidateDatasetConfig, main, validate_dataset

CAM = contract.DEFAULT_CAMERA
ROBOT, HUMAN = contract.Embodiment.ROBOT, contract.Embodiment.HUMAN


def _write(root, frames_per_episode: list[list[dict]], features: dict | None = None) -> None:
    dataset = LeRobotDataset.create(
        "local/corrupt",
        fps=contract.DEFAULT_FPS,
        features=features or contract.demo_features(FIXTURE_HEIGHT, FIXTURE_WIDTH),
        root=root,
        robot_type=contract.ROBOT_TYPE,
        use_videos=False,
    )
    for frames in frames_per_episode:
        for frame in frames:
            dataset.add_frame(frame)
        dataset.save_episode()
    dataset.finalize()


def _frames(embodiment, count=4):
    return [demo_frame(embodiment, i, FIXTURE_HEIGHT, FIXTURE_WIDTH) for i in range(count)]


def test_clean_fixture_passes_and_cli_exits_zero(tmp_path):
    make_demo_dataset(tmp_path / "clean")
    assert validate_dataset("local/lidea_fixture", tmp_path / "clean") == []
    with pytest.raises(SystemExit) as exit_info:
        main(ValidateDatasetConfig(repo_id="local/lidea_fixture", root=str(tmp_path / "clean")))
    assert exit_info.value.code == 0


def test_every_frame_violation_is_named_with_episode_and_frame(tmp_path, capsys):
    robot, human = _frames(ROBOT), _frames(HUMAN)
    K = contract.intrinsics_key(CAM)
    robot[0][K] = robot[0][K].copy()
    robot[0][K][0] = -robot[0][K][0]
    T = contract.extrinsics_key(CAM)
    robot[1][T] = robot[1][T].copy() * np.float32(1.1)
    robot[1][T][15] = 1.0
    robot[2][contract.STATE_KEY] = robot[2][contract.STATE_KEY].copy()
    robot[2][contract.STATE_KEY][3:9] = [1, 0, 0, 0.5, 0.5, 0]
    robot[3][contract.ACTION_KEY] = robot[3][contract.ACTION_KEY].copy()
    robot[3][contract.ACTION_KEY][9] = 0.1
    robot[3][contract.hand_mask_key(CAM)] = contract.hand_mask_frame_value(
        np.ones((FIXTURE_HEIGHT, FIXTURE_WIDTH))
    )
    human[0][contract.EMBODIMENT_KEY] = np.array([3.0], np.float32)
    human[1][contract.HAND_KEYPOINTS_KEY] = np.zeros(63, np.float32)
    human[2][contract.hand_mask_key(CAM)] = PIL.Image.fromarray(
        np.full((FIXTURE_HEIGHT, FIXTURE_WIDTH), 128, np.uint8)
    )
    human[3][contract.JOINTS_KEY] = np.full(7, np.nan, np.float32)
    _write(tmp_path / "bad", [robot, human])

    found = {
        (v.check, v.key, v.episode, v.frame) for v in validate_dataset("local/corrupt", tmp_path / "bad")
    }
    assert found == {
        ("valid K", K, 0, 0),
        ("rigid extrinsics", T, 0, 1),
        ("rot6d orthonormal", contract.STATE_KEY, 0, 2),
        ("width within stroke", contract.ACTION_KEY, 0, 3),
        ("robot mask empty", contract.hand_mask_key(CAM), 0, 3),
        ("embodiment tag", contract.EMBODIMENT_KEY, 1, 0),
        ("human keypoints", contract.HAND_KEYPOINTS_KEY, 1, 1),
        ("mask binary", contract.hand_mask_key(CAM), 1, 2),
        ("finite", contract.JOINTS_KEY, 1, 3),
    }
    with pytest.raises(SystemExit) as exit_info:
        main(ValidateDatasetConfig(repo_id="local/corrupt", root=str(tmp_path / "bad")))
    assert exit_info.value.code == 1
    report = capsys.readouterr().out
    assert "9 contract violation(s)" in report and "episode 1 frame 1" in report


def test_feature_violations(tmp_path):
    features = contract.demo_features(FIXTURE_HEIGHT, FIXTURE_WIDTH)
    del features[contract.JOINTS_KEY]
    features[contract.extrinsics_key(CAM)] = {"dtype": "float32", "shape": (12,), "names": None}
    features[contract.depth_key(CAM)] = {**features[contract.depth_key(CAM)], "info": None}
    features[contract.EMBODIMENT_KEY] = {"dtype": "int64", "shape": (1,), "names": None}
    frames = _frames(ROBOT, count=1)
    for frame in frames:
        del frame[contract.JOINTS_KEY]
        frame[contract.extrinsics_key(CAM)] = frame[contract.extrinsics_key(CAM)][:12]
        frame[contract.EMBODIMENT_KEY] = np.array([0])
    _write(tmp_path / "features", [frames], features)
    found = {
        (v.check, v.key) for v in validate_dataset("local/corrupt", tmp_path / "features", check_images=False)
    }
    assert {
        ("feature present", contract.JOINTS_KEY),
        ("feature shape", contract.extrinsics_key(CAM)),
        ("depth info", contract.depth_key(CAM)),
        ("feature dtype", contract.EMBODIMENT_KEY),
    } <= found


def test_pair_dataset_roi_box(tmp_path):
    features = contract.pair_features(1, height=32, width=48)
    dataset = LeRobotDataset.create(
        "local/pairs", fps=10, features=features, root=tmp_path / "pairs", use_videos=False
    )
    for box in ([2, 3, 40, 30], [10, 5, 60, 20], [20, 10, 5, 30]):
        image = np.zeros((32, 48, 3), np.uint8)
        dataset.add_frame(
            {
                contract.PAIR_HUMAN_KEY: image,
                contract.PAIR_PSEUDO_ROBOT_KEY: image,
                contract.ROI_BOX_KEY: np.array(box, np.float32),
                "task": "pairs",
            }
        )
    dataset.save_episode()
    dataset.finalize()
    violations = validate_dataset("local/pairs", tmp_path / "pairs")
    assert [(v.check, v.frame) for v in violations] == [
        ("roi_box inside image", 1),
        ("roi_box inside image", 2),
    ]


def test_stage_one_triplets_add_the_robot_image_only_to_stage_one():
    keys = set(contract.pair_features(1, height=32, width=48, with_robot=True))
    assert {contract.PAIR_HUMAN_KEY, contract.PAIR_PSEUDO_ROBOT_KEY, contract.PAIR_ROBOT_KEY} <= keys
    assert contract.PAIR_ROBOT_KEY not in contract.pair_features(1, height=32, width=48)
    with pytest.raises(ValueError, match="with_robot"):
        contract.pair_features(2, with_robot=True)


def test_a_truncated_parquet_file_is_reported_by_name_not_raised(tmp_path, capsys):
    root = tmp_path / "truncated"
    make_demo_dataset(root)
    data_file = sorted((root / "data").rglob("*.parquet"))[0]
    data_file.write_bytes(data_file.read_bytes()[:200])
    violations = validate_dataset("local/lidea_fixture", root)
    assert [v.check for v in violations] == ["file readable"]
    assert violations[0].key == str(data_file.relative_to(root))
    with pytest.raises(SystemExit) as exit_info:
        main(ValidateDatasetConfig(repo_id="local/lidea_fixture", root=str(root)))
    assert exit_info.value.code == 1
    assert "[file readable] data/" in capsys.readouterr().out


def test_an_undecodable_frame_is_reported_and_the_other_frames_are_checked(tmp_path, monkeypatch):
    root = tmp_path / "undecodable"
    make_demo_dataset(root)
    decode = LeRobotDataset.__getitem__

    def broken_second_frame(self, index):
        if index == 1:
            raise OSError("image file is truncated")
        return decode(self, index)

    monkeypatch.setattr(LeRobotDataset, "__getitem__", broken_second_frame)
    violations = validate_dataset("local/lidea_fixture", root)
    assert [(v.check, v.episode, v.frame) for v in violations] == [("frame decodable", 0, 1)]
    assert "image file is truncated" in violations[0].found
