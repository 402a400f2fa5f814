"""Hostile but realistic inputs (issue 13): nothing lost, nothing silently wrong, one clear error line.

One test per class of the issue's "bad" list, plus the error-line convention of every ``lidea-*`` command.
Each asserts what the message names and that nothing outside the job's own files changed (checksums of a
planted neighbour folder, of the input, of an existing output). The cases and their outcomes are tabulated in
docs/reliability.md.
"""

import dataclasses
import hashlib
import json
import logging
import math
import os
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
import torch
from contract_fixtures import demo_frame
from fixtures_datasets import read_episodes, write_human_rgbd
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from lerobot_lidea.convert import cli as convert_cli
from lerobot_lidea.convert import cli_synthesize
from lerobot_lidea.dataset import contract, sharded_writer
from lerobot_lidea.geometry import FilterAndFillParams, depth_to_points, filter_and_fill, fit_gripper_to_hand
from lerobot_lidea.geometry.hand_fit import fit_gripper_to_hand_sequence
from lerobot_lidea.processors import FilterAndFillProcessorStep
from lerobot_lidea.robot import cli_calibrate
from lerobot_lidea.sim import cli_demos, cli_pairs, recording
from lerobot_lidea.utils.cli import USAGE_EXIT_CODE
from lerobot_lidea.utils.workdir import MARKER_FILE, claim_work_dir

REPO = "local/test"
RGBD_SIZE = ["--image_height=32", "--image_width=48", f"--repo_id={REPO}"]
SIM_TINY = dict(image_width=32, image_height=24, keep_failed=True, episode_length=3)
ROOT = Path(__file__).resolve().parents[1]


def digest(path: Path) -> dict[str, str]:
    """relative path -> sha1 of every file under ``path`` (empty folders as "<dir>")."""
    path = Path(path)
    if not path.exists():
        return {}
    result = {}
    for item in sorted(path.rglob("*")):
        key = item.relative_to(path).as_posix()
        result[key] = hashlib.sha1(item.read_bytes()).hexdigest() if item.is_file() else "<dir>"
    return result


def plant_user_folder(path: Path) -> dict[str, str]:
    """A folder of the user's own, with a file and a subfolder; returns its checksums."""
    (path / "mine").mkdir(parents=True)
    (path / "notes.txt").write_text("my notes, not a work folder")
    (path / "mine" / "data.bin").write_bytes(os.urandom(64))
    return digest(path)


def error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert err, "no error output"
    assert not any("Traceback" in line for line in err), "\n".join(err)
    assert "Couldn't instantiate" not in err[-1]
    return err[-1]


def run_cli(main, prog: str, args: list[str], monkeypatch, argv_style: bool):
    """Run a command in-process; returns the SystemExit (exit code 2 expected for user errors)."""
    with pytest.raises(SystemExit) as exit_info:
        if argv_style:
            main(list(args))
        else:
            monkeypatch.setattr(sys, "argv", [prog, *args])
            main()
    return exit_info.value


# --- 1. work folders: never adopt or delete a folder the job did not create


def _convert_into(tmp_path: Path, root: Path) -> SystemExit:
    write_human_rgbd(tmp_path / "src", num_frames=3, width=48, height=32)
    args = ["human-rgbd", f"--src={tmp_path / 'src'}", f"--root={root}", *RGBD_SIZE]
    return run_cli(convert_cli.main, "lidea-convert", args, None, True)


def _synthesize_into(tmp_path: Path, root: Path) -> SystemExit:
    from contract_fixtures import make_demo_dataset

    make_demo_dataset(tmp_path / "demos", repo_id="local/demos", frames_per_episode=1)
    args = [
        "--stage=2",
        f"--src={tmp_path / 'demos'}",
        "--src_repo_id=local/demos",
        f"--root={root}",
        *RGBD_SIZE,
    ]
    return run_cli(cli_synthesize.main, "lidea-synthesize-pseudo", args, None, True)


def _sim_main(main, cfg) -> SystemExit:
    with pytest.raises(SystemExit) as exit_info:
        main(cfg)
    return exit_info.value


def _sim_demos_into(tmp_path: Path, root: Path) -> SystemExit:
    cfg = cli_demos.SimDemosConfig(num_episodes=1, root=str(root), repo_id="local/demos", **SIM_TINY)
    return _sim_main(cli_demos.main, cfg)


def _sim_pairs_into(tmp_path: Path, root: Path) -> SystemExit:
    cfg = cli_pairs.SimPairsConfig(
        num_frames=1,
        frames_per_sequence=1,
        image_width=SIM_TINY["image_width"],
        image_height=SIM_TINY["image_height"],
        root=str(root),
        repo_id="local/pairs",
    )
    return _sim_main(cli_pairs.main, cfg)


@pytest.mark.parametrize(
    "prog, run_into",
    [
        ("lidea-convert", _convert_into),
        ("lidea-synthesize-pseudo", _synthesize_into),
        ("lidea-sim-demos", _sim_demos_into),
        ("lidea-sim-pairs", _sim_pairs_into),
    ],
    ids=["convert", "synthesize-pseudo", "sim-demos", "sim-pairs"],
)
def test_work_folders_the_job_did_not_create_are_refused_and_untouched(
    tmp_path, lerobot_home, capsys, prog, run_into
):
    root = tmp_path / "out"
    shards = Path(f"{root}.shards")
    planted = plant_user_folder(shards)
    exit_ = run_into(tmp_path, root)
    assert exit_.code == USAGE_EXIT_CODE
    line = error_line(capsys)
    assert line.startswith(f"{prog}: error:") and f"{shards} exists" in line, line
    assert MARKER_FILE in line and "untouched" in line, line
    assert digest(shards) == planted and not root.exists()
    assert not list(tmp_path.glob(".out.shards.*"))  # no staging folder of the claim left behind


# --- 2. a finished output of another command is refused, not reported as done


def test_rerun_into_a_finished_output_with_another_source_is_refused(tmp_path, lerobot_home, capsys):
    for name in ("a", "b"):
        write_human_rgbd(tmp_path / name, num_frames=4, width=48, height=32)  # frames 0 and 3 kept
    root = tmp_path / "out"
    args = [f"--root={root}", *RGBD_SIZE]
    convert_cli.main(["human-rgbd", f"--src={tmp_path / 'a'}", *args])
    finished = digest(root)
    capsys.readouterr()
    exit_ = run_cli(
        convert_cli.main, "lidea-convert", ["human-rgbd", f"--src={tmp_path / 'b'}", *args], None, True
    )
    assert exit_.code == USAGE_EXIT_CODE
    line = error_line(capsys)
    assert f"--root={root}" in line and "another command" in line and "--src" in line
    assert digest(root) == finished and not Path(f"{root}.shards").exists()
    # Other output options are another command too; the same command prints the stored summary.
    with pytest.raises(SystemExit, match="another command"):
        convert_cli.main(["human-rgbd", f"--src={tmp_path / 'a'}", *args, "--fps=5"])
    convert_cli.main(["human-rgbd", f"--src={tmp_path / 'a'}", *args])
    assert "episodes written: 2" in capsys.readouterr().out and digest(root) == finished


# --- 3. missing frames and episodes are named; timestamps follow the source's frame numbers


def test_missing_rgbd_files_are_named_and_never_shift_frames(tmp_path, lerobot_home):
    src = tmp_path / "src"
    truth = write_human_rgbd(src, num_frames=9, width=48, height=32)  # 30 fps -> frames 0, 3, 6 at 10 fps
    (src / "play_000" / "color" / "000003.png").unlink()  # a kept frame: skipped, the episode is split
    (src / "play_001" / "color" / "000004.png").unlink()  # not a kept frame: must not shift frames 6, 7, ...
    (src / "play_001" / "depth" / "000006.png").unlink()  # depth missing in an episode with depth
    shutil.copytree(src / "play_001", src / "play_002")
    (src / "play_002" / "intrinsics.json").unlink()  # an episode folder without intrinsics
    shutil.copytree(src / "play_001", src / "play_003")
    (src / "play_003" / "meta.json").write_text(json.dumps({"fps": 25}))  # another rate: skip it, not the run
    shutil.copytree(src / "play_001", src / "play_004")
    npz = src / "play_004" / "poem" / "000003.npz"
    npz.write_bytes(npz.read_bytes()[:40])  # truncated
    source = digest(src)
    summary = convert_cli.convert(
        convert_cli.parse_subcommand(
            ["human-rgbd", f"--src={src}", f"--root={tmp_path / 'out'}", *RGBD_SIZE, "--min_frames=1"],
            convert_cli.ConvertConfig,
            "lidea-convert",
        )
    )
    skipped = {(s.episode, s.frame): f"{s.path}: {s.field}: {s.reason}" for s in summary.skipped}
    assert skipped.keys() == {
        ("play_002", None),
        ("play_003", None),
        ("play_000", "000003"),
        ("play_001", "000006"),
        ("play_004", "000003"),
        ("play_004", "000006"),
    }
    assert (
        "play_003/meta.json: fps: --fps=10 must divide the recording rate 25" in skipped[("play_003", None)]
    )
    assert "play_004/poem/000003.npz: hand keypoints: unreadable .npz" in skipped[("play_004", "000003")]
    assert "play_002/intrinsics.json: intrinsics: file is missing" in skipped[("play_002", None)]
    assert "play_000/color/000003.png: rgb: file is missing" in skipped[("play_000", "000003")]
    assert "play_001/depth/000006.png: depth: file is missing" in skipped[("play_001", "000006")]
    [split] = summary.repaired
    assert split.episode == "play_000" and "split" in split.reason and "2 continuous episode" in split.reason
    assert (summary.episodes, summary.frames) == (4, 5)
    text = summary.format()
    assert "skipped: 2 episodes, 4 frames" in text and "repaired: 1 episodes, 0 frames" in text

    episodes = read_episodes(tmp_path / "out", REPO)
    T = {name: truth.T_world_cam[name] for name in ("play_000", "play_001")}
    keypoints = {name: np.stack(truth.keypoints_cam[name]) for name in T}  # source frames 0, 3, 6

    def base(name, index):
        return keypoints[name][index] @ T[name][:3, :3].T + T[name][:3, 3]

    # play_000: frame 0, then (after the skipped frame 3) frame 6 starting an episode of its own.
    for episode, source_frame in zip(episodes[:2], (0, 2), strict=True):
        np.testing.assert_allclose(
            episode[contract.HAND_KEYPOINTS_KEY].reshape(-1, 21, 3)[0],
            base("play_000", source_frame),
            atol=1e-5,
        )
        assert episode["timestamp"].tolist() == [0.0]
    # play_001: frames 0 and 3 exactly (not 0 and 5, as stems listed from color/ alone would give).
    np.testing.assert_allclose(
        episodes[2][contract.HAND_KEYPOINTS_KEY].reshape(-1, 21, 3),
        np.stack([base("play_001", 0), base("play_001", 1)]),
        atol=1e-5,
    )
    np.testing.assert_allclose(episodes[2]["timestamp"], [0.0, 0.1], atol=1e-6)
    assert digest(src) == source  # the input is only read


# --- 4. numeric flags are checked when parsed, before anything is written


@pytest.mark.parametrize(
    ("main", "prog", "args", "argv_style", "flag"),
    [
        (
            convert_cli.main,
            "lidea-convert",
            ["human-rgbd", "--src=SRC", "--max_episodes=-1"],
            True,
            "--max_episodes",
        ),
        (convert_cli.main, "lidea-convert", ["human-rgbd", "--src=SRC", "--fps=0"], True, "--fps"),
        (
            convert_cli.main,
            "lidea-convert",
            ["dexycb", "--src=SRC", "--num_workers=-2"],
            True,
            "--num_workers",
        ),
        (
            convert_cli.main,
            "lidea-convert",
            ["human-rgbd", "--src=SRC", "--depth_units_per_metre=0"],
            True,
            "--depth_units_per_metre",
        ),
        (
            cli_synthesize.main,
            "lidea-synthesize-pseudo",
            ["--stage=2", "--src=SRC", "--smoothing=-1"],
            True,
            "--smoothing",
        ),
        (cli_demos.main, "lidea-sim-demos", ["--num_episodes=-3", "--root=OUT"], False, "--num_episodes"),
        (cli_demos.main, "lidea-sim-demos", ["--image_width=0", "--root=OUT"], False, "--image_width"),
        (cli_demos.main, "lidea-sim-demos", ["--seed=-1", "--root=OUT"], False, "--seed"),
        (
            cli_pairs.main,
            "lidea-sim-pairs",
            ["--sequences_per_shard=0", "--root=OUT"],
            False,
            "--sequences_per_shard",
        ),
    ],
)
def test_numeric_flags_are_checked_at_parse_time(
    tmp_path, lerobot_home, monkeypatch, capsys, main, prog, args, argv_style, flag
):
    (tmp_path / "src").mkdir()
    before = digest(tmp_path)
    args = [a.replace("SRC", str(tmp_path / "src")).replace("OUT", str(tmp_path / "out")) for a in args]
    monkeypatch.chdir(tmp_path)
    exit_ = run_cli(main, prog, args, monkeypatch, argv_style)
    assert exit_.code == USAGE_EXIT_CODE
    line = error_line(capsys)
    assert line.startswith(f"{prog}: error: {flag} must be"), line
    assert digest(tmp_path) == before  # no job file, no work folder: the corrected command is not blocked


# --- 5. camera calibration: K is validated; saving keeps the file's other keys


def test_calibration_validates_k_and_keeps_the_files_other_keys(tmp_path, monkeypatch, capsys):
    path = tmp_path / "lab_arm.json"
    eye = list(map(float, np.eye(4).ravel()))
    path.write_text(
        json.dumps({"cameras": {"side": {"T_base_cam": eye}}, "lerobot": {"motor": 3}, "note": "x"})
    )
    before = digest(tmp_path)
    base = [
        "--robot.type=flexiv_rizon4",
        f"--robot.calibration_dir={tmp_path}",
        "--robot.id=lab_arm",
        "--method=manual",
        "--xyz=[1.0, 0.0, 0.5]",
        "--quat_wxyz=[1, 0, 0, 0]",
    ]
    for bad_k, named in (
        ("[0,0,320,0,0,240,0,0,0]", "fx=K[0,0]"),
        ("[600,0,320,0,600,240,0,0,0]", "[0, 0, 1]"),
    ):
        exit_ = run_cli(
            cli_calibrate.main, "lidea-calibrate-camera", [*base, f"--K={bad_k}"], monkeypatch, False
        )
        assert exit_.code == USAGE_EXIT_CODE
        line = error_line(capsys)
        assert line.startswith("lidea-calibrate-camera: error: --K") and named in line, line
        assert digest(tmp_path) == before
    monkeypatch.setattr(sys, "argv", ["lidea-calibrate-camera", *base, "--K=[600,0,320,0,600,240,0,0,1]"])
    cli_calibrate.main()
    stored = json.loads(path.read_text())
    assert stored["lerobot"] == {"motor": 3} and stored["note"] == "x"  # kept
    assert set(stored["cameras"]) == {"side", "front"} and stored["cameras"]["front"]["K"][0] == 600


# --- 6. sim resume: the chunk's rename is the commit point; a killed run's leftover never wedges a rerun


def _sim_config(root: Path) -> cli_demos.SimDemosConfig:
    return cli_demos.SimDemosConfig(
        num_episodes=2, episodes_per_shard=1, root=str(root), repo_id=f"local/{root.name}", **SIM_TINY
    )


def test_sim_resume_after_a_kill_before_the_rename(tmp_path, lerobot_home):
    # Reference: started on the work folder of a run killed before it committed any shard, with another job
    # (e.g. a bad argument, corrected since): it is taken over, not refused.
    reference = tmp_path / "reference"
    stale = Path(f"{reference}.shards")
    claim_work_dir(stale, recording.WORK_DIR_OWNER)
    plan = {"job": "demos", "fingerprint": json.dumps({"image_width": 0}), "episodes": ["0", "1"]}
    (stale / sharded_writer.PLAN_FILE).write_text(json.dumps(plan))
    (stale / "chunk-00000000.tmp").mkdir()
    cli_demos.main(_sim_config(reference))
    assert not stale.exists()

    root = tmp_path / "resumed"
    neighbour = plant_user_folder(tmp_path / f".{root.name}.tmp")  # the old merge folder's name: not ours
    cfg = _sim_config(root)
    shards_dir = Path(f"{root}.shards")
    claim_work_dir(shards_dir, recording.WORK_DIR_OWNER)
    fingerprint = json.dumps(dataclasses.asdict(cfg), sort_keys=True, default=str)
    plan = {"job": "demos", "fingerprint": fingerprint, "episodes": ["0", "1"]}
    (shards_dir / sharded_writer.PLAN_FILE).write_text(json.dumps(plan))
    # A kill right after shard 0's dataset was finalized in `chunk-00000000.tmp`, before its rename.
    leftover = shards_dir / "chunk-00000000.tmp"
    cli_demos.write_demo_shard(cfg, [0], leftover)
    assert leftover.is_dir() and not sharded_writer.chunk_dir(shards_dir, 0).exists()
    cli_demos.main(cfg)
    assert not shards_dir.exists() and digest(tmp_path / f".{root.name}.tmp") == neighbour
    resumed, single = (
        LeRobotDataset(cfg.repo_id, root=root),
        LeRobotDataset("local/reference", root=reference),
    )
    assert resumed.num_episodes == single.num_episodes == 2 and len(resumed) == len(single)
    for i in range(len(single)):
        for key in (contract.STATE_KEY, contract.ACTION_KEY, "episode_index", "timestamp"):
            np.testing.assert_array_equal(resumed[i][key], single[i][key], err_msg=key)


# --- 7. no silent coercions in the API


def _processor_observation(embodiment: float, width: float | None = None) -> dict:
    frame = demo_frame(contract.Embodiment.HUMAN, 0, 24, 32)
    state = torch.from_numpy(frame[contract.STATE_KEY]).clone()
    if width is not None:
        state[9] = width
    camera = contract.DEFAULT_CAMERA
    return {
        contract.rgb_key(camera): torch.from_numpy(frame[contract.rgb_key(camera)]).permute(2, 0, 1) / 255.0,
        contract.depth_key(camera): torch.from_numpy(
            frame[contract.depth_key(camera)].astype(np.float32)
        ).permute(2, 0, 1),
        contract.hand_mask_key(camera): torch.ones(1, 24, 32) * 0.0,
        contract.intrinsics_key(camera): torch.from_numpy(frame[contract.intrinsics_key(camera)]),
        contract.extrinsics_key(camera): torch.from_numpy(frame[contract.extrinsics_key(camera)]),
        contract.STATE_KEY: state,
        contract.EMBODIMENT_KEY: torch.tensor([embodiment]),
    }


def test_api_raises_instead_of_coercing():
    nan = math.nan
    with pytest.raises(ValueError, match="workspace_min must be 3 finite numbers"):
        FilterAndFillParams(workspace_min=(nan, nan, nan))
    with pytest.raises(ValueError, match="workspace_min must be <= workspace_max"):
        FilterAndFillParams(workspace_min=(2.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="gripper_color must be RGB in"):
        FilterAndFillParams(gripper_color=(300.0, 0.0, 0.0))

    depth = np.full((24, 32), 0.8, np.float32)
    K = np.array([[30.0, 0, 15.5], [0, 30.0, 11.5], [0, 0, 1]])
    T_tcp = np.eye(4)
    T_tcp[2, 3] = 0.3
    for embodiment in (0.7, 0.4, 2, nan):
        with pytest.raises(ValueError, match="embodiment must be"):
            filter_and_fill(
                depth, K, np.eye(4), T_tcp, 0.05, embodiment, params=FilterAndFillParams(fill=False)
            )
    with pytest.raises(ValueError, match=r"float rgb must be in \[0, 1\].*300.*pass uint8"):
        depth_to_points(depth, K, rgb=np.full((24, 32, 3), 300.0, np.float32))
    with pytest.raises(ValueError, match=r"float rgb must be in \[0, 1\]"):
        depth_to_points(depth, K, rgb=np.full((24, 32, 3), nan, np.float32))

    step = FilterAndFillProcessorStep(
        filter_robot=False, max_points=3000, voxel_size=0.01, gripper_point_spacing=0.01
    )
    assert step.observation(_processor_observation(1.0))[contract.POINTCLOUD_MASK_KEY].any()  # valid input
    for embodiment in (0.4, 0.6, 0.7):
        with pytest.raises(ValueError, match=r"observation.embodiment\[0\] must be exactly 0"):
            step.observation(_processor_observation(embodiment))
    for width in (0.5, -0.3):
        with pytest.raises(ValueError, match=r"observation.state\[0\] gripper width .* got"):
            step.observation(_processor_observation(1.0, width))
    with pytest.raises(ValueError, match="workspace_min"):
        FilterAndFillProcessorStep(filter_robot=False, workspace_min=[nan, 0.0, 0.0])

    keypoints = demo_frame(contract.Embodiment.HUMAN, 0, 24, 32)[contract.HAND_KEYPOINTS_KEY].reshape(21, 3)
    with pytest.raises(ValueError, match="tip_bias must be finite"):
        fit_gripper_to_hand(keypoints, tip_bias=nan)
    with pytest.raises(ValueError, match="tip_bias must be >= 0"):
        fit_gripper_to_hand(keypoints, tip_bias=-0.01)
    for smoothing in (nan, math.inf, -1.0):
        with pytest.raises(ValueError, match="smoothing must be finite and >= 0"):
            fit_gripper_to_hand_sequence(np.stack([keypoints] * 3), smoothing=smoothing)


def test_training_time_state_errors_name_the_key_the_episode_and_the_frame():
    from lerobot.processor.converters import create_transition

    step = FilterAndFillProcessorStep(
        filter_robot=False, max_points=3000, voxel_size=0.01, gripper_point_spacing=0.01
    )
    where = {"episode_index": torch.tensor([4]), "index": torch.tensor([17])}
    origin = r" \(sample 0, episode 4, dataset index 17\)"
    valid = step(create_transition(observation=_processor_observation(1.0), complementary_data=where))
    assert valid["observation"][contract.POINTCLOUD_MASK_KEY].any()
    for value in (math.nan, math.inf):
        observation = _processor_observation(1.0)
        observation[contract.STATE_KEY][0] = value  # before: "T_base_tcp must be finite", no key or frame
        with pytest.raises(
            ValueError, match=rf"observation\.state\[0\] contains NaN or inf values.*{origin}"
        ):
            step(create_transition(observation=observation, complementary_data=where))
    observation = _processor_observation(1.0)
    observation[contract.STATE_KEY] = observation[contract.STATE_KEY][:7]
    with pytest.raises(ValueError, match=rf"observation\.state\[0\] must be the 10-value.*\(7,\){origin}"):
        step(create_transition(observation=observation, complementary_data=where))
    with pytest.raises(ValueError, match=rf"gripper width .* got 0\.5{origin}"):
        step(create_transition(observation=_processor_observation(1.0, 0.5), complementary_data=where))
    observation = _processor_observation(1.0)
    observation[contract.STATE_KEY][1] = math.nan
    with pytest.raises(
        ValueError, match=r"observation\.state\[0\] contains NaN or inf values.* \(sample 0\)$"
    ):
        step.observation(observation)  # a bare observation: only the sample is known


_JOINT_LIMIT = '<axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/>'


def _urdf_joint(name: str, parent: str, child: str, origin: str = "") -> str:
    return (
        f'<joint name="{name}" type="revolute">{origin}<parent link="{parent}"/><child link="{child}"/>'
        f"{_JOINT_LIMIT}</joint>"
    )


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "not valid XML"),
        (
            '<robot name="r"><link name="a"/><link name="b"/><link name="c"/>'
            + _urdf_joint("j1", "a", "b")
            + _urdf_joint("j2", "b", "c")
            + _urdf_joint("j3", "c", "a")
            + "</robot>",
            "cycle through link",
        ),
        ('<robot name="r"><link name="a"/>' + _urdf_joint("j", "a", "a") + "</robot>", "cycle through link"),
        (
            '<robot name="r"><link name="a"/><link name="b"/><link name="c"/>'
            + _urdf_joint("j1", "a", "c")
            + _urdf_joint("j2", "b", "c")
            + "</robot>",
            "child of two joints",
        ),
        (  # before: "could not convert string to float: 'x'", no file named
            '<robot name="r"><link name="a"/><link name="b"/>'
            + _urdf_joint("j", "a", "b", '<origin xyz="1 x 2"/>')
            + "</robot>",
            "not a valid URDF .*'x'",
        ),
    ],
    ids=["empty_file", "cycle_of_three", "self_loop", "two_parents", "bad_number"],
)
def test_a_malformed_urdf_fails_with_one_error_naming_the_file(tmp_path, text, message):
    from lerobot_lidea.geometry.robot_filter import RobotFilter

    path = tmp_path / "hostile.urdf"
    path.write_text(text)
    before = digest(tmp_path)
    with pytest.raises(ValueError, match=rf"^{re.escape(str(path))}: .*{message}"):
        RobotFilter.from_urdf(path)
    assert digest(tmp_path) == before


# --- 8. every lidea-* command: one `error:` line naming the flag/file/field, exit code 2


BAD_INVOCATIONS = {  # prog -> (arguments, argv-style main, text the error line names)
    "lidea-demo": (["--seed=-1"], False, "--seed"),
    "lidea-validate-dataset": (["--repo_id=a/b", "--root=TMP/none"], False, "--root=TMP/none"),
    "lidea-sim-demos": (["--task=nope", "--root=TMP/out"], False, "unknown task 'nope'"),
    "lidea-sim-pairs": (["--stage=3"], False, "--stage"),
    "lidea-distill": (["--lr=abc"], True, "lr"),
    "lidea-align-report": ([], True, "--teacher"),
    "lidea-push-encoder": (["TMP/nothing", "--repo_id=a/b", "--dry_run=true"], True, "TMP/nothing"),
    "lidea-convert": (
        ["human-rgbd", "--src=TMP/none", "--root=TMP/out"],
        True,
        "TMP/none: src: not a directory",
    ),
    "lidea-synthesize-pseudo": (["--stage=2", "--src=TMP", "--root=TMP/out"], True, "not a LeRobotDataset"),
    "lidea-calibrate-camera": (["--robot.type=flexiv_rizon4", "--method=nope"], False, "--method"),
    "lidea-report": (["--num_stages=0"], False, "--num_stages"),
    "lidea-benchmark": (
        ["--eval_episodes=0", "--output_dir=TMP/bench"],
        True,
        "--eval_episodes must be >= 1",
    ),
}


def _console_scripts() -> dict[str, str]:
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    return {name: target for name, target in scripts.items() if name.startswith("lidea-")}


def test_every_command_ends_a_user_error_with_one_error_line(tmp_path, lerobot_home, monkeypatch, capsys):
    import importlib

    scripts = _console_scripts()
    assert scripts.keys() == BAD_INVOCATIONS.keys(), "a new lidea-* command needs a bad-input case here"
    monkeypatch.chdir(tmp_path)
    before = digest(tmp_path)
    for prog, target in scripts.items():
        module, function = target.split(":")
        main = getattr(importlib.import_module(module), function)
        args, argv_style, named = BAD_INVOCATIONS[prog]
        args = [a.replace("TMP", str(tmp_path)) for a in args]
        exit_ = run_cli(main, prog, args, monkeypatch, argv_style)
        assert exit_.code == USAGE_EXIT_CODE, prog
        line = error_line(capsys)
        assert line.startswith((f"{prog}: error:", "error:")), line
        assert named.replace("TMP", str(tmp_path)) in line, line
        assert digest(tmp_path) == before, prog


def test_validate_dataset_reports_corrupt_metadata_files_and_refuses_a_folder_that_is_not_a_dataset(
    tmp_path, lerobot_home, monkeypatch, capsys
):
    from contract_fixtures import make_demo_dataset

    from lerobot_lidea.dataset import validate

    # Earlier in-process commands left logging.basicConfig handlers on streams pytest has closed since.
    monkeypatch.setattr(logging.getLogger(), "handlers", [])
    (tmp_path / "empty").mkdir()
    good = tmp_path / "good"
    make_demo_dataset(good, repo_id="local/good", frames_per_episode=1)
    bad_info, bad_episodes, bad_shape = (
        tmp_path / "bad_info",
        tmp_path / "bad_episodes",
        tmp_path / "bad_shape",
    )
    shutil.copytree(good, bad_info)
    (bad_info / "meta" / "info.json").write_text("{not json")
    shutil.copytree(good, bad_episodes)
    episodes = sorted((bad_episodes / "meta" / "episodes").rglob("*.parquet"))[0]
    episodes.write_bytes(episodes.read_bytes()[:50])
    shutil.copytree(good, bad_shape)
    (bad_shape / "meta" / "info.json").write_text("[]")  # JSON, but not a LeRobotDataset's info
    before = digest(tmp_path)

    def validate_cli(root: Path) -> int:
        args = ["--repo_id=local/good", f"--root={root}", "--check_images=false"]
        return run_cli(validate.main, "lidea-validate-dataset", args, monkeypatch, False).code

    # A folder that is not a dataset is the user's mistake: one error line, exit code 2.
    assert validate_cli(tmp_path / "empty") == USAGE_EXIT_CODE
    line = error_line(capsys)
    assert line.startswith("lidea-validate-dataset: error:"), line
    assert line.endswith(f"--root={tmp_path / 'empty'}: not a LeRobotDataset (no meta/info.json)"), line
    # A dataset with a corrupt metadata file is an invalid dataset: a violation naming the file, exit code 1.
    for root, reported in (
        (bad_info, "[file readable] meta/info.json: expected a readable JSON file, found JSONDecodeError: "),
        (
            bad_episodes,
            f"[file readable] {episodes.relative_to(bad_episodes)}: expected a readable parquet file, "
            "found ArrowInvalid: ",
        ),
        (bad_shape, "[metadata loadable] meta: expected loadable dataset metadata, found "),
    ):
        assert validate_cli(root) == 1, root
        out, err = capsys.readouterr()
        assert "Traceback" not in err and "error:" not in err, err
        assert out.startswith("1 contract violation(s):") and reported in out, out
    assert validate_cli(good) == 0 and capsys.readouterr().out.startswith("OK")
    assert digest(tmp_path) == before  # only read


def test_debug_shows_the_traceback_and_the_console_script_exits_2(tmp_path, monkeypatch, capsys):
    exit_ = run_cli(
        cli_demos.main, "lidea-sim-demos", ["--task=nope", "--root=x", "--debug"], monkeypatch, False
    )
    assert exit_.code == USAGE_EXIT_CODE
    err = capsys.readouterr().err
    assert "Traceback" in err and err.strip().splitlines()[-1].startswith(
        "lidea-sim-demos: error: unknown task"
    )
    # The real console script, in its own process: one line, exit code 2, nothing left behind.
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    script = shutil.which("lidea-sim-demos") or str(Path(sys.executable).parent / "lidea-sim-demos")
    result = subprocess.run(
        [script, "--image_width=0", f"--root={tmp_path / 'out'}"], capture_output=True, text=True, env=env
    )
    assert result.returncode == USAGE_EXIT_CODE
    assert (
        result.stderr.strip().splitlines()[-1] == "lidea-sim-demos: error: --image_width must be >= 16, got 0"
    )
    assert "Traceback" not in result.stderr and list(tmp_path.iterdir()) == []
