"""lidea-report: loss curves from lerobot-train logs, per-stage success from lerobot-eval's eval_info.json."""

import json

import pytest

from lerobot_lidea.cli.report import parse_train_log, stage_success_rates, write_report


def _write_run(run_dir, losses, max_rewards, successes):
    run_dir.mkdir(parents=True)
    lines = [
        f"INFO ot_train.py:641 step:{s} smpl:{8 * s} ep:1 epch:0.10 loss:{loss:.3f} grdn:1.0 lr:1e-04"
        for s, loss in losses
    ]
    (run_dir / "train.log").write_text("\n".join(["noise line", *lines]))
    (run_dir / "eval").mkdir()
    metrics = {"max_rewards": max_rewards, "successes": successes, "sum_rewards": max_rewards}
    (run_dir / "eval" / "eval_info.json").write_text(json.dumps({"per_task": [{"metrics": metrics}]}))


def test_stage_rates_follow_the_fraction_of_stages_reached(tmp_path):
    _write_run(tmp_path / "a", [(10, 1.0), (20, 0.5)], [0.0, 0.5, 1.0, 1.0], [False, False, True, True])
    rates = stage_success_rates(tmp_path / "a" / "eval" / "eval_info.json", num_stages=2)
    assert rates == {"episodes": 4, "success": 50.0, "stages": [75.0, 50.0]}


def test_train_log_parsing_reads_step_suffixes(tmp_path):
    log = tmp_path / "train.log"
    log.write_text(
        "step:1K smpl:8K ep:3 epch:1.00 loss:0.250 grdn:1\nstep:999 smpl:1 ep:1 epch:1 loss:0.5 grdn:1\n"
    )
    assert parse_train_log(log) == [(1000, 0.25), (999, 0.5)]


def test_report_writes_pictures_and_tables(tmp_path):
    _write_run(tmp_path / "robot", [(10, 1.0), (20, 0.4)], [0.5, 1.0], [False, True])
    results = write_report({"robot": tmp_path / "robot"}, tmp_path / "report", num_stages=2)
    assert results["robot"]["loss_curve"][-1] == (20, 0.4)
    for name in ("loss_curves.png", "success.png", "report.md", "report.json"):
        assert (tmp_path / "report" / name).stat().st_size > 0
    assert "| robot | 2 | 100 | 50 | 50 | 0.4000 |" in (tmp_path / "report" / "report.md").read_text()


def test_missing_eval_info_names_the_file(tmp_path):
    with pytest.raises(FileNotFoundError, match="eval_info.json"):
        stage_success_rates(tmp_path / "nope" / "eval_info.json", num_stages=2)


def test_train_log_parsing_counts_through_lerobots_rounded_thousands(tmp_path):
    # LeRobot prints steps 1100..1499 as "1K" and 1500..2000 as "2K"
    printed = ["800", "900", "1K", "1K", "1K", "1K", "1K", "2K", "2K", "2K", "2K", "2K", "2K"]
    log = tmp_path / "train.log"
    log.write_text("".join(f"step:{s} smpl:1 ep:1 epch:1 loss:0.1 grdn:1\n" for s in printed))
    assert [step for step, _ in parse_train_log(log)] == list(range(800, 2001, 100))
