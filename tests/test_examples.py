"""examples/*.sh, each run end to end at its tiny size (``TINY=1``) so that none rots, and what each wrote."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
EXAMPLE_TIMEOUT_S = 900


def run_example(name: str, tmp_path: Path, out: str = "out") -> subprocess.CompletedProcess:
    """``bash examples/<name>.sh <out>`` at the tiny size, from ``tmp_path``, offline, with the venv's
    commands; fails the test with the script's output if it fails."""
    env = {
        **os.environ,
        "TINY": "1",
        "HF_HUB_OFFLINE": "1",
        "WANDB_MODE": "disabled",
        "MUJOCO_GL": "osmesa",
        "PYOPENGL_PLATFORM": "osmesa",
        "OMP_NUM_THREADS": "1",  # the commands' torch threads: 2 cores, often shared
        "HF_LEROBOT_HOME": str(tmp_path / "lerobot_home"),
        "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
    }
    result = subprocess.run(
        ["bash", str(EXAMPLES / f"{name}.sh"), out],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=EXAMPLE_TIMEOUT_S,
    )
    assert result.returncode == 0, f"{name}.sh failed:\n{result.stdout[-3000:]}\n{result.stderr[-6000:]}"
    return result


def info(root: Path) -> dict:
    """A LeRobotDataset's ``meta/info.json``."""
    return json.loads((root / "meta" / "info.json").read_text())


def assert_wrote_only_under_out(tmp_path: Path) -> None:
    assert {p.name for p in tmp_path.iterdir()} <= {"out", "lerobot_home"}


@pytest.mark.slow
def test_convert_hpp_pairs_synthesises_an_hpp_folder_and_converts_it(tmp_path):
    result = run_example("convert_hpp_pairs", tmp_path)
    out = tmp_path / "out"
    assert (out / "hpp" / "hpp.json").is_file()
    human, pairs = info(out / "human"), info(out / "pairs")
    assert human["total_episodes"] == pairs["total_episodes"] == 1
    assert pairs["total_frames"] == human["total_frames"] == 6  # every frame of the episode became a pair
    assert {"observation.images.human", "observation.images.pseudo_robot"} <= set(pairs["features"])
    assert "pairs: out/pairs" in result.stdout
    assert_wrote_only_under_out(tmp_path)


@pytest.mark.slow
def test_record_flexiv_sim_and_convert_writes_the_raw_recording_and_its_contract_dataset(tmp_path):
    run_example("record_flexiv_sim_and_convert", tmp_path)
    out = tmp_path / "out"
    raw, converted = info(out / "raw"), info(out / "contract")
    assert raw["robot_type"] == "flexiv_rizon4" and raw["total_episodes"] == converted["total_episodes"] == 1
    assert 0 < converted["total_frames"] == raw["total_frames"]
    assert "observation.images.front_depth" in raw["features"]
    assert converted["features"]["observation.state"]["shape"] == [10]  # TCP [x, y, z, r6, width]
    assert (out / "calibration").is_dir()  # not in LeRobot's home folder
    assert_wrote_only_under_out(tmp_path)


@pytest.mark.slow
def test_distill_on_sim_pairs_distils_both_stages_reports_them_and_dry_runs_the_push(tmp_path):
    result = run_example("distill_on_sim_pairs", tmp_path)
    out = tmp_path / "out"
    for stage in (1, 2):
        encoder = out / f"stage{stage}" / "distill" / "encoder"
        assert (encoder / "config.json").is_file() and (encoder / "distillation.json").is_file()
        assert json.loads((encoder / "distillation.json").read_text())["stage"] == stage
        assert info(out / f"stage{stage}" / "pairs_train")["total_frames"] == 4
    reports = sorted(p.parent.relative_to(out).as_posix() for p in out.rglob("align_report.json"))
    assert reports == ["stage1/align_after", "stage2/align_after", "transitive/align_E_R"]  # tiny: one each
    card = out / "stage2" / "distill" / "encoder" / "README.md"
    assert "model card written to out/stage2/distill/encoder/README.md" in result.stdout
    assert "dry run: would push" in result.stdout and "your-name/lidea-e_r-sim" in result.stdout
    assert "your-name/lidea-e_r-sim" in card.read_text()
    assert_wrote_only_under_out(tmp_path)


@pytest.mark.slow
def test_mixed_human_robot_training_trains_a_checkpoint_and_evaluates_it(tmp_path):
    result = run_example("mixed_human_robot_training", tmp_path)
    out = tmp_path / "out"
    mixed = info(out / "mixed")
    assert mixed["total_episodes"] == 2 and mixed["total_frames"] == 12  # 1 robot + 1 human episode of 6
    policy = out / "train" / "checkpoints" / "last" / "pretrained_model"
    assert json.loads((policy / "config.json").read_text())["type"] == "lidea"
    assert (policy / "model.safetensors").is_file()
    overall = json.loads((out / "eval" / "eval_info.json").read_text())["overall"]
    assert overall["n_episodes"] == 1 and 0 <= overall["pc_success"] <= 100
    assert f"success: {overall['pc_success']} % of 1 episodes" in result.stdout
    assert_wrote_only_under_out(tmp_path)


def test_an_example_refuses_an_output_folder_it_did_not_make(tmp_path):
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep me")
    env = {**os.environ, "TINY": "1"}
    for name in ("convert_hpp_pairs", "mixed_human_robot_training"):
        result = subprocess.run(
            ["bash", str(EXAMPLES / f"{name}.sh"), str(foreign)], env=env, capture_output=True, text=True
        )
        assert result.returncode == 2, result.stderr
        assert f"{name}: error: {foreign} exists and was not made by this example" in result.stderr
    made = tmp_path / "made"
    made.mkdir()
    (made / ".lidea_example").write_text("convert_hpp_pairs TINY=0\n")  # another size
    result = subprocess.run(
        ["bash", str(EXAMPLES / "convert_hpp_pairs.sh"), str(made)], env=env, capture_output=True, text=True
    )
    assert result.returncode == 2 and "made by 'convert_hpp_pairs TINY=0'" in result.stderr
    assert sorted(p.name for p in tmp_path.rglob("*")) == [".lidea_example", "made", "mine", "notes.txt"]


def test_a_rerun_skips_the_finished_steps_and_redoes_an_interrupted_one(tmp_path):
    """``convert_hpp_pairs.sh`` in a folder it made: stub commands record what the rerun calls."""
    stubs, calls = tmp_path / "bin", tmp_path / "calls.txt"
    stubs.mkdir()
    for name in ("lidea-sim-demos", "lidea-synthesize-pseudo", "lidea-convert", "lidea-validate-dataset"):
        (stubs / name).write_text(f'#!/bin/sh\necho "{name} $*" >> {calls}\n')
        (stubs / name).chmod(0o755)
    out = tmp_path / "out"
    for done in ("human/meta/info.json", "hpp/hpp.json"):
        (out / done).parent.mkdir(parents=True)
        (out / done).write_text("{}")
    (out / "pairs").mkdir()
    (out / "pairs" / "left_by_an_interrupted_run").write_text("")
    (out / ".lidea_example").write_text("convert_hpp_pairs TINY=1\n")
    env = {**os.environ, "TINY": "1", "PATH": f"{stubs}{os.pathsep}{os.environ['PATH']}"}
    result = subprocess.run(
        ["bash", str(EXAMPLES / "convert_hpp_pairs.sh"), str(out)], env=env, capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.count("done before, skipped") == 2
    assert [line.split()[:2] for line in calls.read_text().splitlines()] == [
        ["lidea-convert", "hpp"],
        ["lidea-validate-dataset", "--repo_id=local/hpp_pairs"],
    ]
    assert not (out / "pairs").exists()  # the interrupted step's folder was cleared before it was redone
