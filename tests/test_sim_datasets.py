"""lidea-sim-demos / lidea-sim-pairs write contract-valid LeRobotDatasets; sharding is deterministic."""

import json

import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_lidea.dataset import contract, sharded_writer
from lerobot_lidea.dataset.validate import validate_dataset
from lerobot_lidea.sim import cli_demos, cli_pairs, recording
from lerobot_lidea.utils.workdir import claim_work_dir

TINY = dict(image_width=64, image_height=48, keep_failed=True)


def _demos(tmp_path, name, **overrides):
    args = dict(task="stack", embodiment="robot", num_episodes=1, episode_length=5, **TINY)
    args.update(overrides)
    root = tmp_path / name
    cfg = cli_demos.SimDemosConfig(repo_id=f"local/{name}", root=str(root), **args)
    cli_demos.main(cfg)
    return f"local/{name}", root


def test_human_demos_are_contract_valid_and_carry_hand_data(tmp_path, lerobot_home):
    repo_id, root = _demos(tmp_path, "human", embodiment="human", episode_length=8)
    assert validate_dataset(repo_id, root) == []
    dataset = LeRobotDataset(repo_id, root=root)
    assert dataset.meta.robot_type == contract.ROBOT_TYPE and dataset.fps == contract.DEFAULT_FPS
    frame = dataset[3]
    assert frame[contract.EMBODIMENT_KEY].item() == contract.Embodiment.HUMAN
    assert frame[contract.JOINTS_KEY].abs().sum() == 0
    assert frame[contract.HAND_KEYPOINTS_KEY].abs().sum() > 0
    assert frame[contract.hand_mask_key()].sum() > 0  # the hand is in view
    # Human actions are the next frame's fitted virtual gripper.
    np.testing.assert_allclose(dataset[3][contract.ACTION_KEY], dataset[4][contract.STATE_KEY], atol=1e-6)


def test_robot_demos_are_contract_valid(tmp_path, lerobot_home):
    # Long enough for the gripper to close on the lid (a squeezed gripper must still report a width >= 0).
    repo_id, root = _demos(
        tmp_path, "robot", task="close_lid", episode_length=25, image_width=32, image_height=24
    )
    assert validate_dataset(repo_id, root) == []
    frame = LeRobotDataset(repo_id, root=root)[2]
    assert frame[contract.EMBODIMENT_KEY].item() == contract.Embodiment.ROBOT
    assert frame[contract.hand_mask_key()].sum() == 0 and frame[contract.HAND_KEYPOINTS_KEY].abs().sum() == 0
    assert frame[contract.depth_key()].max() > 300  # float millimetres


def test_sharded_writing_merges_into_the_same_dataset(tmp_path, lerobot_home):
    sharded_id, sharded_root = _demos(
        tmp_path, "sharded", num_episodes=3, episodes_per_shard=1, episode_length=3
    )
    single_id, single_root = _demos(
        tmp_path, "single", num_episodes=3, episodes_per_shard=3, episode_length=3
    )
    assert not (tmp_path / "sharded.shards").exists()
    sharded, single = (
        LeRobotDataset(sharded_id, root=sharded_root),
        LeRobotDataset(single_id, root=single_root),
    )
    assert sharded.num_episodes == single.num_episodes == 3
    assert validate_dataset(sharded_id, sharded_root) == []
    for i in range(len(single)):
        for key in (contract.STATE_KEY, contract.ACTION_KEY, "episode_index"):
            np.testing.assert_array_equal(sharded[i][key], single[i][key], err_msg=key)


def test_existing_output_or_a_different_job_is_refused(tmp_path, lerobot_home):
    _, root = _demos(tmp_path, "done")
    with pytest.raises(SystemExit, match="already exists"):  # the command's one-line error, exit code 2
        _demos(tmp_path, "done")
    # The work folder of another job, with a finished (committed) shard.
    other = tmp_path / "other.shards"
    claim_work_dir(other, recording.WORK_DIR_OWNER)
    plan = {"job": "demos", "fingerprint": "{}", "episodes": ["0"]}
    (other / sharded_writer.PLAN_FILE).write_text(json.dumps(plan))
    sharded_writer.chunk_dir(other, 0).mkdir()
    (sharded_writer.chunk_dir(other, 0) / sharded_writer.CHUNK_MANIFEST).write_text("[]")
    with pytest.raises(SystemExit, match="different job"):
        _demos(tmp_path, "other")


def test_resume_skips_finished_shards(tmp_path, lerobot_home):
    calls = []

    def writer(cfg, episode_indices, root):
        calls.append(list(episode_indices))
        return cli_demos.write_demo_shard(cfg, episode_indices, root)

    cfg = cli_demos.SimDemosConfig(
        num_episodes=2,
        episodes_per_shard=1,
        episode_length=2,
        repo_id="local/r",
        root=str(tmp_path / "r"),
        **TINY,
    )
    job = recording.SimJob(cfg, cfg.num_episodes, cfg.episodes_per_shard, writer, "demos")
    # An interrupted earlier run: shard 0 finished, not merged.
    sharded_writer.write_sharded(job, tmp_path / "r", shard_index=0, num_shards=2)
    calls.clear()
    results = recording.write_sim_dataset(job, tmp_path / "r")
    assert calls == [[1]] and len(results) == 2
    assert LeRobotDataset("local/r", root=tmp_path / "r").num_episodes == 2


@pytest.mark.parametrize("stage, triplets", [(1, False), (2, False), (1, True)])
def test_pair_datasets_are_contract_valid(tmp_path, lerobot_home, stage, triplets):
    root = tmp_path / f"pairs{stage}"
    cfg = cli_pairs.SimPairsConfig(
        stage=stage,
        real_like_robot=triplets,
        task="close_lid",
        num_frames=3,
        frames_per_sequence=3,
        frame_stride=2,
        image_width=64,
        image_height=48,
        repo_id=f"local/pairs{stage}",
        root=str(root),
    )
    cli_pairs.main(cfg)
    assert validate_dataset(cfg.repo_id, root) == []
    dataset = LeRobotDataset(cfg.repo_id, root=root)
    first, second = cfg.pair_keys
    assert len(dataset) == 3 and dataset.num_episodes == 1
    item = dataset[1]
    assert item[first].shape == item[second].shape == (3, 48, 64)
    assert not np.allclose(item[first].numpy(), item[second].numpy())
    x_min, y_min, x_max, y_max = item[contract.ROI_BOX_KEY].tolist()
    assert 0 <= x_min < x_max <= 63 and 0 <= y_min < y_max <= 47
    if triplets:  # the real-like robot image of the pseudo-robot state
        assert item[contract.PAIR_ROBOT_KEY].shape == (3, 48, 64)
        assert not np.allclose(item[contract.PAIR_ROBOT_KEY].numpy(), item[second].numpy())


def test_triplets_are_a_stage_one_option():
    with pytest.raises(ValueError, match="--real_like_robot=true is for --stage=1"):
        cli_pairs.SimPairsConfig(stage=2, real_like_robot=True)
