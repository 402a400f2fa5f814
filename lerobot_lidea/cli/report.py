"""``lidea-report``: loss curves and per-stage success of LeRobot training/evaluation runs, as PNG + Markdown.

    lidea-report --runs='{robot_only: outputs/demo/robot_only, robot_human: outputs/demo/robot_human}' \\
        --output_dir=outputs/demo/report --num_stages=2

Each run folder holds ``train.log`` (the ``lerobot-train`` output) and ``eval/eval_info.json``
(``lerobot-eval``). Per-stage success comes from the ``lidea_tabletop`` reward, the fraction of task stages
reached so far: stage k of n was reached in an episode iff its ``max_reward >= k / n``.
"""

# No `from __future__ import annotations`: parser.wrap reads the real annotation type of main.
import json
import re
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
from lerobot.configs import parser  # noqa: E402

from lerobot_lidea.utils.cli import command  # noqa: E402
from lerobot_lidea.utils.flags import check_min  # noqa: E402

_TRAIN_LINE = re.compile(r"step:(?P<step>[\d.]+)(?P<suffix>[KMB]?)\s.*?\bloss:(?P<loss>[-\d.eE+]+)")
_SUFFIX = {"": 1, "K": 1_000, "M": 1_000_000, "B": 1_000_000_000}


def parse_train_log(path: Path) -> list[tuple[int, float]]:
    """(step, loss) pairs from a ``lerobot-train`` log (its ``step:… loss:…`` lines)."""
    if not path.is_file():
        raise FileNotFoundError(f"training log not found: {path}")
    points: list[tuple[int, float]] = []
    interval = None  # the logging interval, read from consecutive exact (unsuffixed) steps
    for line in path.read_text(errors="replace").splitlines():
        match = _TRAIN_LINE.search(line)
        if match:
            unit = _SUFFIX[match["suffix"]]
            step = round(float(match["step"]) * unit)
            if points and unit == 1 and step > points[-1][0]:
                interval = min(interval or step, step - points[-1][0])
            if points and unit > 1 and interval:
                # LeRobot rounds 1100..1499 to "1K" and 1500 to "2K": keep counting where that is consistent
                expected = points[-1][0] + interval
                step = expected if abs(step - expected) <= unit / 2 else step
            points.append((step, float(match["loss"])))
    return points


def stage_success_rates(eval_info_path: Path, num_stages: int) -> dict:
    """Overall and per-stage success (%) from ``lerobot-eval``'s ``eval_info.json``."""
    if not eval_info_path.is_file():
        raise FileNotFoundError(f"eval_info.json not found: {eval_info_path}")
    if num_stages < 1:
        raise ValueError(f"num_stages must be >= 1, got {num_stages}")
    info = json.loads(eval_info_path.read_text())
    # lerobot-eval 0.6.1: {"per_task": [{"metrics": {"max_rewards": [...], "successes": [...]}}], ...}
    max_rewards, successes = [], []
    for task in info.get("per_task", []):
        max_rewards += [float(r) for r in task["metrics"]["max_rewards"]]
        successes += [bool(s) for s in task["metrics"]["successes"]]
    if not max_rewards:
        raise ValueError(f"{eval_info_path} has no per-episode results under per_task[].metrics")
    stages = [
        100.0 * sum(r >= (k + 1) / num_stages - 1e-6 for r in max_rewards) / len(max_rewards)
        for k in range(num_stages)
    ]
    success = 100.0 * sum(successes) / len(successes)
    return {"episodes": len(max_rewards), "success": success, "stages": stages}


def write_report(runs: dict[str, Path], output_dir: Path, num_stages: int, title: str = "LIDEA") -> dict:
    """Loss-curve PNG, success PNG, ``report.md`` and ``report.json`` for the given runs."""
    output_dir.mkdir(parents=True, exist_ok=True)
    results = {}
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, run_dir in runs.items():
        curve = parse_train_log(run_dir / "train.log")
        results[name] = {
            "loss_curve": curve,
            **stage_success_rates(run_dir / "eval" / "eval_info.json", num_stages),
        }
        if curve:
            ax.plot([s for s, _ in curve], [loss for _, loss in curve], label=name)
    ax.set(
        xlabel="training step",
        ylabel="diffusion loss (MSE on noise)",
        yscale="log",
        title=f"{title}: training",
    )
    ax.legend()
    fig.tight_layout()
    fig.savefig(output_dir / "loss_curves.png", dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6, 4))
    width = 0.8 / max(len(results), 1)
    for i, (name, res) in enumerate(results.items()):
        xs = [k + i * width for k in range(num_stages)]
        ax.bar(xs, res["stages"], width=width, label=f"{name} ({res['episodes']} episodes)")
    ax.set_xticks(
        [k + 0.4 - width / 2 for k in range(num_stages)],
        [f"stage {_roman(k + 1)}" for k in range(num_stages)],
    )
    ax.set(ylabel="success (%)", ylim=(0, 100), title=f"{title}: evaluation in simulation")
    ax.legend()
    fig.tight_layout()
    fig.savefig(output_dir / "success.png", dpi=120)
    plt.close(fig)

    header = "| run | episodes | " + " | ".join(f"stage {_roman(k + 1)} (%)" for k in range(num_stages))
    lines = [f"# {title} report", "", header + " | success (%) | final loss |"]
    lines.append("|" + "---|" * (num_stages + 4))
    for name, res in results.items():
        final_loss = f"{res['loss_curve'][-1][1]:.4f}" if res["loss_curve"] else "n/a"
        stages = " | ".join(f"{s:.0f}" for s in res["stages"])
        lines.append(f"| {name} | {res['episodes']} | {stages} | {res['success']:.0f} | {final_loss} |")
    lines += ["", "![loss curves](loss_curves.png)", "", "![success](success.png)", ""]
    (output_dir / "report.md").write_text("\n".join(lines))
    (output_dir / "report.json").write_text(json.dumps(results, indent=2))
    return results


def _roman(n: int) -> str:
    return ["I", "II", "III", "IV", "V", "VI", "VII", "VIII"][n - 1] if 1 <= n <= 8 else str(n)


@dataclass
class ReportConfig:
    runs: dict[str, str] = field(default_factory=dict)
    output_dir: str = "outputs/report"
    num_stages: int = 2
    title: str = "LIDEA"

    def __post_init__(self) -> None:
        check_min(self.num_stages, "--num_stages", 1)


@command("lidea-report")
@parser.wrap()
def main(cfg: ReportConfig) -> None:
    if not cfg.runs:
        raise ValueError(
            "--runs must name at least one run folder, e.g. --runs='{robot: outputs/demo/robot_only}'"
        )
    results = write_report(
        {k: Path(v) for k, v in cfg.runs.items()}, Path(cfg.output_dir), cfg.num_stages, cfg.title
    )
    for name, res in results.items():
        print(f"{name}: success {res['success']:.0f}% stages {[f'{s:.0f}' for s in res['stages']]}")
    print(f"report: {Path(cfg.output_dir) / 'report.md'}")


if __name__ == "__main__":
    main()
