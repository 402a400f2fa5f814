"""Learning curve of a ``lerobot-train`` run in ``lidea_tabletop``: loss and evaluated success per step.

    python benchmarks/sim_learning_curve.py --train_log=<out>/train.log \\
        --evals 1000=<eval_1000>/eval_info.json 2000=<eval_2000>/eval_info.json \\
        --num_stages=2 --title="stack, 50 robot demos" --output=docs/images/sim_learning_curve_stack.png

Each ``STEP=PATH[,PATH...]`` names the ``lerobot-eval`` results of the checkpoint saved at STEP (several
results, e.g. of parallel runs on disjoint seed ranges, are pooled). Prints a Markdown table with Wilson 95 %
intervals and writes the PNG.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from lerobot_lidea.benchmark.results import wilson_interval  # noqa: E402
from lerobot_lidea.cli.report import parse_train_log, stage_success_rates  # noqa: E402


def parse_eval_arg(text: str) -> tuple[int, list[Path]]:
    step, sep, paths = text.partition("=")
    if not sep or not step.isdigit() or not paths:
        raise argparse.ArgumentTypeError(f"--evals entries must be STEP=PATH[,PATH...], got {text!r}")
    return int(step), [Path(path) for path in paths.split(",")]


def pooled_rates(paths: list[Path], num_stages: int) -> dict:
    """Episodes, success % and per-stage % over several ``eval_info.json`` files."""
    results = [stage_success_rates(path, num_stages) for path in paths]
    episodes = sum(r["episodes"] for r in results)

    def pooled(values: list[float]) -> float:
        return sum(v * r["episodes"] for v, r in zip(values, results, strict=True)) / episodes

    stages = [pooled([r["stages"][k] for r in results]) for k in range(num_stages)]
    return {"episodes": episodes, "success": pooled([r["success"] for r in results]), "stages": stages}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--train_log", type=Path, required=True)
    parser.add_argument("--evals", type=parse_eval_arg, nargs="+", required=True)
    parser.add_argument("--num_stages", type=int, default=2)
    parser.add_argument("--title", default="")
    parser.add_argument("--output", type=Path, required=True)
    args = parser.parse_args()

    losses = parse_train_log(args.train_log)
    rows = []
    for step, paths in sorted(args.evals):
        rates = pooled_rates(paths, args.num_stages)
        n = rates["episodes"]
        lo, hi = wilson_interval(round(rates["success"] * n / 100), n)
        rows.append((step, n, rates["success"], 100 * lo, 100 * hi, rates["stages"]))

    print(
        "| step | episodes | success % | 95 % CI | "
        + " | ".join(f"stage {k + 1} %" for k in range(args.num_stages))
        + " |"
    )
    print("|---:|---:|---:|---|" + "---:|" * args.num_stages)
    for step, n, success, lo, hi, stages in rows:
        print(
            f"| {step} | {n} | {success:.0f} | {lo:.0f}–{hi:.0f} | "
            + " | ".join(f"{s:.0f}" for s in stages)
            + " |"
        )

    figure, (loss_axis, success_axis) = plt.subplots(1, 2, figsize=(10, 4))
    loss_axis.plot([s for s, _ in losses], [v for _, v in losses])
    loss_axis.set(xlabel="step", ylabel="training loss", yscale="log", title="loss")
    steps = [r[0] for r in rows]
    success = [r[2] for r in rows]
    errors = [[r[2] - r[3] for r in rows], [r[4] - r[2] for r in rows]]
    success_axis.errorbar(steps, success, yerr=errors, marker="o", capsize=4, label="success (Wilson 95 %)")
    for k in range(args.num_stages - 1):
        success_axis.plot(steps, [r[5][k] for r in rows], marker="s", linestyle="--", label=f"stage {k + 1}")
    success_axis.set(xlabel="step", ylabel="%", ylim=(0, 100), title="lerobot-eval success")
    success_axis.legend()
    figure.suptitle(args.title)
    figure.tight_layout()
    args.output.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(args.output, dpi=120)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
