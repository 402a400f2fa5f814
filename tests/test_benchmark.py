"""lidea-benchmark: the smoke preset end to end and resumed, bad input, Wilson intervals, the table."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lerobot_lidea.benchmark.cells import CELL_NAMES
from lerobot_lidea.benchmark.cli import main
from lerobot_lidea.benchmark.config import BenchmarkConfig, EncodersConfig, PolicyRunConfig
from lerobot_lidea.benchmark.results import claim_check, results_table, wilson_interval, write_results
from lerobot_lidea.benchmark.runner import Benchmark

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
SMOKE = CONFIGS / "benchmark_smoke.yaml"
SIM = CONFIGS / "benchmark_sim.yaml"
CELL_FIELDS = (
    "name",
    "robot_demos",
    "human_demos",
    "n_episodes",
    "success",
    "ci95",
    "stage_success",
    "wall_time_s",
    "commands",
    "seeds",
    "git_commit",
)


def _snapshot(folder: Path) -> dict[str, int]:
    return {str(p.relative_to(folder)): p.stat().st_mtime_ns for p in sorted(folder.rglob("*"))}


def _usage_error(capsys, argv: list[str]) -> str:
    """The one error line ``main(argv)`` prints before exiting with code 2."""
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("lidea-benchmark: error: "), lines
    return lines[0]


@pytest.mark.slow
def test_smoke_preset_runs_end_to_end_and_a_rerun_skips_the_finished_cell(
    tmp_path, lerobot_home, monkeypatch, capsys
):
    monkeypatch.setenv("OMP_NUM_THREADS", "1")  # the commands' torch threads: 2 cores, often shared
    out = tmp_path / "bench"
    argv = [f"--config_path={SMOKE}", f"--output_dir={out}"]
    main(argv)

    results = json.loads((out / "results.json").read_text())
    [cell] = results["cells"]
    assert set(CELL_FIELDS) <= set(cell)
    assert (cell["name"], cell["robot_demos"], cell["human_demos"], cell["n_episodes"]) == (
        "lidea_10r_40h",
        1,
        1,
        1,
    )
    assert 0.0 <= cell["ci95"][0] <= cell["success"] <= cell["ci95"][1] <= 1.0
    assert len(cell["stage_success"]) == len(cell["stage_names"]) == 2
    assert cell["wall_time_s"] > 0 and len(cell["git_commit"]["commit"]) == 40
    assert cell["seeds"]["eval"] == [100_000, 100_000] and cell["seeds"]["robot_demos"] == [0, 0]
    commands = {c["stage"]: c["command"] for c in cell["commands"]}
    for script in ("lidea-sim-demos", "lidea-sim-pairs", "lidea-distill", "lerobot-train", "lerobot-eval"):
        assert any(command.startswith(script) for command in commands.values()), script
    assert "--seed=100000" in commands["eval_lidea_10r_40h"]
    assert (
        f"--policy.robot_encoder={out / 'encoders' / 'stage2' / 'encoder'}" in commands["train_lidea_10r_40h"]
    )
    assert set(results["not_run"]) == set(CELL_NAMES) - {"lidea_10r_40h"}
    assert "| lidea_10r_40h | 1 | 1 | in-distribution | 1 |" in (out / "results.md").read_text()
    assert (out / "fig5_robot_share.png").stat().st_size > 5_000
    assert (out / "logs" / "train_lidea_10r_40h.log").is_file() and not (out / ".lock").exists()

    capsys.readouterr()
    before = _snapshot(out / "cells")
    start = time.monotonic()
    main(argv)  # the same command again: nothing is recomputed
    assert time.monotonic() - start < 60
    assert "[lidea_10r_40h] finished earlier, skipped" in capsys.readouterr().out
    assert _snapshot(out / "cells") == before

    everything = _snapshot(out)
    message = _usage_error(capsys, [*argv, "--eval_seed=200000"])
    assert "different benchmark config" in message and "eval_seed" in message
    assert _snapshot(out) == everything  # nothing deleted or written


def test_unknown_cell_is_one_error_line_naming_the_flag(tmp_path):
    out = tmp_path / "bench"
    script = Path(sys.executable).with_name("lidea-benchmark")
    result = subprocess.run(
        [str(script), f"--config_path={SMOKE}", f"--output_dir={out}", "--cells=robot_10,robot_100"],
        capture_output=True,
        text=True,
        env={**os.environ, "HF_HUB_OFFLINE": "1"},
        timeout=300,
    )
    assert result.returncode == 2
    assert (
        result.stderr.strip()
        .splitlines()[-1]
        .startswith("lidea-benchmark: error: --cells: unknown cell(s) robot_100")
    )
    assert not out.exists()


def test_foreign_or_differently_configured_output_dir_is_refused_untouched(tmp_path, capsys):
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("keep")
    message = _usage_error(capsys, [f"--config_path={SMOKE}", f"--output_dir={foreign}"])
    assert "--output_dir" in message and "not a lidea-benchmark folder" in message
    assert (foreign / "notes.txt").read_text() == "keep" and len(list(foreign.iterdir())) == 1

    other = tmp_path / "other"
    Benchmark(BenchmarkConfig(output_dir=str(other), cells="robot_10")).prepare_output_dir()
    (other / "data").mkdir()
    (other / "data" / "partial").write_text("x")
    before = _snapshot(other)
    message = _usage_error(capsys, [f"--config_path={SMOKE}", f"--output_dir={other}"])
    assert "different benchmark config" in message and "nothing was deleted" in message
    assert _snapshot(other) == before


def test_missing_encoder_and_overlapping_seeds_are_named(tmp_path, capsys):
    out = tmp_path / "bench"
    missing = tmp_path / "no_such_encoder"
    message = _usage_error(
        capsys, [f"--config_path={SMOKE}", f"--output_dir={out}", f"--encoders.stage2={missing}"]
    )
    assert "--encoders.stage2" in message and str(missing) in message
    message = _usage_error(capsys, [f"--config_path={SIM}", f"--output_dir={out}", "--eval_seed=10020"])
    assert "overlap" in message and "--eval_seed" in message and "--data.human_seed" in message
    assert not out.exists()


def test_cells_share_data_and_seeds_and_switch_encoders_filters_and_ood(tmp_path):
    bench = Benchmark(BenchmarkConfig(output_dir=str(tmp_path / "bench")))  # the full preset's defaults
    closure = {cell.name: [s.name for s in bench.closure(cell)] for cell in bench.cells}
    assert "train_robot_10" in closure["ood_robot_only"] and "train_ood_robot_only" not in bench.stages
    assert closure["lidea_10r_40h"][:3] == ["data_robot_few", "data_human", "data_mix"]
    assert "distill_stage1" in closure["stage1_only"] and "distill_stage2" not in closure["stage1_only"]
    assert not any(name.startswith(("pairs", "distill")) for name in closure["no_distill"])
    assert not any(name.startswith(("pairs", "distill")) for name in closure["human_only_no_distill"])
    assert "data_robot_few" not in closure["human_only_no_filter"] + closure["human_only_no_distill"]
    commands = {name: stage.command for name, stage in bench.stages.items()}
    evals = [commands[f"eval_{name}"] for name in CELL_NAMES]
    assert all("--seed=100000" in c and "--eval.n_episodes=50" in c for c in evals)
    assert [("--env.ood=true" in c) for c in evals] == [n.startswith("ood_") for n in CELL_NAMES]
    for name in ("no_filter_both", "human_only_no_filter"):
        assert all(
            f"--policy.{f}=false" in commands[f"train_{name}"]
            for f in ("filter_human", "filter_robot", "fill_gripper")
        )
    assert "--policy.filter_human=false" in commands["train_no_filter_human"]
    assert "--policy.filter_robot=true" in commands["train_no_filter_human"]
    teacher = tmp_path / "bench" / "encoders" / "teacher"
    assert f"--policy.robot_encoder={teacher} " in commands["train_no_distill"]
    assert (
        "stage1/encoder" in commands["train_stage1_only"] and "stage2/encoder" in commands["train_human_only"]
    )
    assert "human_sampling_ratio" not in commands["train_robot_50"] + commands["train_human_only"]
    assert "--policy.human_sampling_ratio=0.5" in commands["train_lidea_10r_40h"]
    assert "--ood=true" in commands["data_human_ood"] and "--seed=10" in commands["data_robot_rest"]
    ranges = BenchmarkConfig(encoders=EncodersConfig(pairs_frames=8)).seed_ranges()
    assert ranges["--encoders.stage1_seed"] == (30_000, 30_000)  # one sequence of 8 frames


def test_more_training_processes_run_lerobot_train_under_accelerate_launch(tmp_path):
    plain = BenchmarkConfig(output_dir=str(tmp_path / "plain"))
    assert Benchmark(plain).stages["train_robot_50"].command.startswith("lerobot-train ")
    cfg = BenchmarkConfig(
        output_dir=str(tmp_path / "ddp"), policy=PolicyRunConfig(num_processes=2, batch_size=8)
    )
    command = Benchmark(cfg).stages["train_robot_50"].command
    assert command.startswith("accelerate launch --multi_gpu --num_processes=2 ")
    assert "--batch_size=8" in command
    assert command.split()[4].endswith("lerobot-train")
    assert "num_processes" not in plain.fingerprint_fields()["policy"]  # 1 = absent: old folders keep theirs
    assert cfg.fingerprint_fields()["policy"]["num_processes"] == 2
    with pytest.raises(Exception, match="--policy.num_processes must be >= 1"):
        BenchmarkConfig(policy=PolicyRunConfig(num_processes=0)).validate()


def test_pretrained_teacher_is_a_stage_zero_distillation_every_encoder_user_waits_for(tmp_path):
    plain = BenchmarkConfig(output_dir=str(tmp_path / "plain"))
    plain.validate()
    cfg = BenchmarkConfig(
        output_dir=str(tmp_path / "bench"),
        encoders=EncodersConfig(teacher_pretrain_preset="distill_pretrain_tiny.yaml"),
    )
    bench = Benchmark(cfg)
    pretrain = bench.stages["pretrain_teacher"]
    teacher = tmp_path / "bench" / "encoders" / "teacher"
    assert "--stage=0" in pretrain.command and f"--teacher={teacher} " in pretrain.command
    assert f"--pairs.root={tmp_path / 'bench' / 'data' / 'human'}" in pretrain.command
    assert pretrain.needs == ("encoder_teacher", "data_human")
    closure = {cell.name: [s.name for s in bench.closure(cell)] for cell in bench.cells}
    assert "pretrain_teacher" in closure["robot_10"] and "pretrain_teacher" in closure["lidea_10r_40h"]
    pretrained = tmp_path / "bench" / "encoders" / "teacher_pretrained" / "encoder"
    assert f"--teacher={pretrained} " in bench.stages["distill_stage1"].command
    assert f"--policy.human_encoder={pretrained} " in bench.stages["train_robot_10"].command
    # Off = absent from the fingerprint (folders made before the option keep theirs); on = a new config.
    assert "teacher_pretrain_preset" not in plain.fingerprint_fields()["encoders"]
    assert cfg.fingerprint() != plain.fingerprint()
    with pytest.raises(Exception, match="--encoders.teacher_pretrain_preset"):
        BenchmarkConfig(encoders=EncodersConfig(teacher_pretrain_preset="nope.yaml")).validate()


def test_wilson_interval():
    lo, hi = wilson_interval(5, 10)
    assert (round(lo, 4), round(hi, 4)) == (0.2366, 0.7634)
    assert wilson_interval(0, 1)[0] == 0.0 and round(wilson_interval(0, 1)[1], 4) == 0.7935
    assert round(wilson_interval(50, 50)[0], 4) == 0.9287 and wilson_interval(50, 50)[1] == 1.0
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def _record(name: str, robot: int, human: int, successes: int, n: int = 50, fig5: str | None = None) -> dict:
    return {
        "name": name,
        "robot_demos": robot,
        "human_demos": human,
        "eval_ood": False,
        "robot_share": robot / 50,
        "fig5": fig5,
        "n_episodes": n,
        "success": successes / n,
        "ci95": list(wilson_interval(successes, n)),
        "stage_success": [min(1.0, (successes + 10) / n), successes / n],
    }


def test_results_table_claim_and_files(tmp_path):
    cells = [
        _record("robot_10", 10, 0, 10, fig5="robot only"),
        _record("robot_50", 50, 0, 40, fig5="robot only"),
        _record("lidea_10r_40h", 10, 40, 35, fig5="LIDEA (+ human demos)"),
    ]
    table = results_table(cells, ["pick", "place"]).splitlines()
    assert table[0].startswith("| cell | robot demos | human demos | eval | episodes | stage 1: pick (%)")
    assert table[4] == "| lidea_10r_40h | 10 | 40 | in-distribution | 50 | 90 | 70 | 70 | 56–81 |"
    assert "70 %" in claim_check(cells) and "0.9 x 80 % = 72 %: does not hold" in claim_check(cells)
    assert claim_check(cells[:1]) is None
    header = {
        "task": "stack",
        "stage_names": ["pick", "place"],
        "eval_episodes": 50,
        "eval_seeds": [100_000, 100_049],
        "fingerprint": "abc",
    }
    write_results(tmp_path, cells, header, ["human_only"])
    assert json.loads((tmp_path / "results.json").read_text())["cells"][2]["name"] == "lidea_10r_40h"
    assert "Not run yet: human_only." in (tmp_path / "results.md").read_text()
    assert (tmp_path / "fig5_robot_share.png").stat().st_size > 5_000
