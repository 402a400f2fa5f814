"""The backported column-pruned delta query returns exactly what LeRobot 0.6.1's row query returns."""

from __future__ import annotations

import torch
from contract_fixtures import make_demo_dataset
from lerobot.datasets import dataset_reader
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_lidea.dataset import lerobot_backports


def _items(root, repo_id, indices):
    delta = {"action": [i / 10 for i in range(6)], "observation.state": [-0.1, 0.0]}
    dataset = LeRobotDataset(repo_id, root=root, delta_timestamps=delta)
    return [dataset[i] for i in indices]


def test_column_query_equals_row_query(tmp_path, monkeypatch):
    import lerobot_policy_lidea  # noqa: F401  (the plugin import installs the backport)

    root, repo_id = tmp_path / "demos", "local/backport"
    make_demo_dataset(root, repo_id, frames_per_episode=4)
    assert dataset_reader.DatasetReader._query_hf_dataset is lerobot_backports._query_hf_dataset_by_column
    indices = list(range(8))  # two episodes; late frames pad past their episode's end
    fast = _items(root, repo_id, indices)
    monkeypatch.setattr(dataset_reader.DatasetReader, "_query_hf_dataset", lerobot_backports.LEROBOT_QUERY)
    slow = _items(root, repo_id, indices)
    for a, b in zip(fast, slow, strict=True):
        assert a.keys() == b.keys()
        for key in a:
            if isinstance(a[key], torch.Tensor):
                assert torch.equal(a[key], b[key]), key
            else:
                assert a[key] == b[key], key
