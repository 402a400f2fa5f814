"""Kill-and-resume, sharding and parallel workers all end with the dataset of one uninterrupted run."""

import hashlib
import json
import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fixtures_datasets import assert_contract_valid, read_episodes, write_dexycb
from lerobot.datasets import aggregate

from lerobot_lidea.convert.cli import main
from lerobot_lidea.utils.workdir import MARKER_FILE

REPO = "local/test"
OPTIONS = ["--image_height=48", "--image_width=64", f"--repo_id={REPO}", "--episodes_per_chunk=1"]
KILLER = textwrap.dedent(
    """
    # Runs lidea-convert and SIGKILLs itself (no cleanup runs) when adding frame number N + 1.
    import os, signal, sys
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    count, calls, add_frame = int(sys.argv[1]), 0, LeRobotDataset.add_frame

    def add_frame_or_die(self, frame):
        global calls
        calls += 1
        if calls > count:
            os.kill(os.getpid(), signal.SIGKILL)
        return add_frame(self, frame)

    LeRobotDataset.add_frame = add_frame_or_die
    from lerobot_lidea.convert.cli import main
    main(sys.argv[2:])
    """
)


class Crash(BaseException):
    """An abrupt stop that no ``except Exception`` handler catches."""


def convert_args(src: Path, root: Path, *extra: str) -> list[str]:
    return ["dexycb", f"--src={src}", f"--root={root}", *OPTIONS, *extra]


def run_killed(tmp_path: Path, count: int, args: list[str]) -> None:
    script = tmp_path / "killer.py"
    script.write_text(KILLER)
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    result = subprocess.run([sys.executable, str(script), str(count), *args], env=env, capture_output=True)
    assert result.returncode == -signal.SIGKILL, result.stderr.decode()[-2000:]


def dataset_content(root: Path) -> dict:
    """Everything a reader sees, without the run-specific summary: data, episodes metadata, info, stats."""
    data = pd.concat(
        [pd.read_parquet(p) for p in sorted((root / "data").rglob("*.parquet"))], ignore_index=True
    )
    episodes = pd.concat(
        [pd.read_parquet(p) for p in sorted((root / "meta" / "episodes").rglob("*.parquet"))]
    )
    return {
        "data": data.map(lambda v: hashlib.sha1(v["bytes"]).hexdigest() if isinstance(v, dict) else v),
        "episodes": episodes.reset_index(drop=True),
        "info": json.loads((root / "meta" / "info.json").read_text()),
        "stats": json.loads((root / "meta" / "stats.json").read_text()),
    }


def assert_same_dataset(a: Path, b: Path) -> None:
    """Same frames, episodes, info and stats; which parquet file holds an episode may differ (a grouped merge
    keeps the groups' files apart)."""
    left, right = dataset_content(a), dataset_content(b)
    pd.testing.assert_frame_equal(left["data"].astype(str), right["data"].astype(str))
    layout = [c for c in left["episodes"].columns if c.endswith(("chunk_index", "file_index"))]
    pd.testing.assert_frame_equal(
        left["episodes"].drop(columns=layout).astype(str), right["episodes"].drop(columns=layout).astype(str)
    )
    assert left["info"] == right["info"]
    assert left["stats"].keys() == right["stats"].keys()
    for key, stats in left["stats"].items():  # merged in another grouping: equal up to float rounding
        for name, value in stats.items():
            np.testing.assert_allclose(value, right["stats"][key][name], rtol=1e-6, err_msg=f"{key}.{name}")


@pytest.mark.slow
def test_kill_anywhere_then_resume(tmp_path, monkeypatch):
    src = tmp_path / "src"
    write_dexycb(src)  # 2 episodes (cameras) of 2 frames
    reference = tmp_path / "reference"
    main(convert_args(src, reference))
    root = tmp_path / "out"
    run_killed(tmp_path, 3, convert_args(src, root))  # SIGKILL inside episode 2 (at its frame 2 of 2)
    shards = Path(f"{root}.shards")
    assert not root.exists()
    assert sorted(p.name for p in shards.iterdir()) == [
        MARKER_FILE,  # the work folder is the job's own
        "chunk-00000000",
        "chunk-00000001.tmp",
        "plan.json",
    ]
    copy_episode = aggregate.aggregate_data

    def crash_on_second_episode(src_meta, *args, **kwargs):
        if src_meta.root.name != "chunk-00000000":
            raise Crash
        return copy_episode(src_meta, *args, **kwargs)

    monkeypatch.setattr(aggregate, "aggregate_data", crash_on_second_episode)
    with pytest.raises(Crash):  # episodes done, stopped in the middle of the merge
        main(convert_args(src, root))
    assert not root.exists() and (shards / "merged.tmp").exists()
    monkeypatch.setattr(aggregate, "aggregate_data", copy_episode)
    main(convert_args(src, root))
    assert not shards.exists()
    assert_same_dataset(reference, root)
    assert [len(e["frame_index"]) for e in read_episodes(root, REPO)] == [2, 2]  # none lost or doubled
    assert_contract_valid(root, REPO)


def test_changed_options_refuse_to_resume(tmp_path):
    src = tmp_path / "src"
    write_dexycb(src)
    root = tmp_path / "out"
    main(convert_args(src, root, "--num_shards=2", "--shard_index=0"))  # an unfinished conversion
    with pytest.raises(SystemExit, match="other options"):
        main(convert_args(src, root, "--base_frame=world"))


@pytest.mark.slow
def test_shards_workers_and_grouped_merge_match_a_single_run(tmp_path):
    src = tmp_path / "src"
    write_dexycb(src, num_sequences=2)  # 4 episodes
    reference = tmp_path / "reference"
    main(convert_args(src, reference))
    sharded = tmp_path / "sharded"
    grouped = ["--num_shards=2", "--merge_group_size=2"]
    main(convert_args(src, sharded, *grouped, "--shard_index=1"))
    assert not sharded.exists()  # a shard only converts its episodes
    # The run without --shard_index converts what is left (shard 0) with 2 workers, merges 2 groups of 2
    # episodes in parallel, then the groups.
    main(convert_args(src, sharded, *grouped, "--num_workers=2"))
    assert_same_dataset(reference, sharded)
