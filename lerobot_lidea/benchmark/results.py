"""The benchmark's results: Wilson intervals, ``results.json``, the Markdown table and the Fig. 5 plot.

Rates are fractions in [0, 1] in ``results.json`` and percentages in the table and the plot. Stage k of n
counts as reached in an episode iff the episode's ``max_reward >= k / n`` (``lidea-report``'s rule).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from lerobot_lidea.cli.report import stage_success_rates  # noqa: E402

Z_95 = 1.959964  # standard normal quantile of 0.975
CLAIM_FRACTION = 0.9  # the claim: lidea_10r_40h reaches >= 0.9 x robot_50
PLOT_FILE = "fig5_robot_share.png"


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (fractions in [0, 1])."""
    if n < 1 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n and n >= 1, got {successes} of {n}")
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    # At 0 or n successes the bound is exactly 0 or 1 (rounding would leave 1e-16 off).
    return (0.0 if successes == 0 else centre - half), (1.0 if successes == n else centre + half)


def eval_metrics(eval_info: Path, num_stages: int) -> dict:
    """Success and per-stage success with Wilson 95 % intervals from ``lerobot-eval``'s ``eval_info.json``."""
    rates = stage_success_rates(eval_info, num_stages)
    n = rates["episodes"]
    counts = [round(percent * n / 100) for percent in (rates["success"], *rates["stages"])]
    overall = json.loads(eval_info.read_text()).get("overall", {})
    return {
        "n_episodes": n,
        "success": counts[0] / n,
        "ci95": list(wilson_interval(counts[0], n)),
        "stage_success": [c / n for c in counts[1:]],
        "stage_ci95": [list(wilson_interval(c, n)) for c in counts[1:]],
        "avg_max_reward": overall.get("avg_max_reward"),
    }


def _percent(value: float) -> str:
    return f"{100 * value:.0f}"


def results_table(cells: list[dict], stage_names: list[str]) -> str:
    """The cells as a Markdown table in the paper's form: per-stage success and success, in %."""
    stages = " | ".join(f"stage {k + 1}: {name} (%)" for k, name in enumerate(stage_names))
    lines = [
        f"| cell | robot demos | human demos | eval | episodes | {stages} | success (%) | 95 % CI (%) |",
        "|---|---:|---:|---|---:|" + "---:|" * len(stage_names) + "---:|---|",
    ]
    for cell in cells:
        per_stage = " | ".join(_percent(s) for s in cell["stage_success"])
        lo, hi = cell["ci95"]
        lines.append(
            f"| {cell['name']} | {cell['robot_demos']} | {cell['human_demos']} | "
            f"{'OOD' if cell['eval_ood'] else 'in-distribution'} | {cell['n_episodes']} | {per_stage} | "
            f"{_percent(cell['success'])} | {_percent(lo)}–{_percent(hi)} |"
        )
    return "\n".join(lines)


def claim_check(cells: list[dict]) -> str | None:
    """One line comparing ``lidea_10r_40h`` with 0.9 x ``robot_50``, if both were measured."""
    by_name = {cell["name"]: cell for cell in cells}
    if "lidea_10r_40h" not in by_name or "robot_50" not in by_name:
        return None
    lidea, robot = by_name["lidea_10r_40h"], by_name["robot_50"]
    target = CLAIM_FRACTION * robot["success"]
    verdict = "holds" if lidea["success"] >= target else "does not hold"
    return (
        f"Claim (lidea_10r_40h >= {CLAIM_FRACTION} x robot_50): {_percent(lidea['success'])} % "
        f"(95 % CI {_percent(lidea['ci95'][0])}–{_percent(lidea['ci95'][1])}) against "
        f"{CLAIM_FRACTION} x {_percent(robot['success'])} % = {100 * target:.0f} %: {verdict} on these "
        f"{lidea['n_episodes']} + {robot['n_episodes']} episodes."
    )


def plot_robot_share(cells: list[dict], path: Path, title: str) -> None:
    """Fig. 5: success against the share of robot demos, robot-only cells vs LIDEA cells (Wilson 95 %)."""
    series: dict[str, list[dict]] = {}
    for cell in cells:
        if cell["fig5"]:
            series.setdefault(cell["fig5"], []).append(cell)
    fig, ax = plt.subplots(figsize=(6, 4))
    styles = (("s", 1.0, (4, 4)), ("o", -1.0, (4, -10)))  # marker, x dodge (points of %), label offset
    for (label, members), (marker, dodge, offset) in zip(sorted(series.items()), styles, strict=False):
        members = sorted(members, key=lambda c: c["robot_share"])
        xs = [100 * c["robot_share"] + dodge for c in members]
        ys = [100 * c["success"] for c in members]
        errors = [
            [y - 100 * c["ci95"][0] for y, c in zip(ys, members, strict=True)],
            [100 * c["ci95"][1] - y for y, c in zip(ys, members, strict=True)],
        ]
        ax.errorbar(xs, ys, yerr=errors, marker=marker, capsize=4, label=label)
        for x, y, c in zip(xs, ys, members, strict=True):
            ax.annotate(c["name"], (x, y), textcoords="offset points", xytext=offset, fontsize=7)
    robot_50 = next((c for c in cells if c["name"] == "robot_50"), None)
    if robot_50 is not None:
        ax.axhline(
            100 * CLAIM_FRACTION * robot_50["success"], color="grey", linestyle=":", label="0.9 x robot_50"
        )
    ax.set(
        xlabel="robot demos (% of the full robot set)",
        ylabel="success (%)",
        xlim=(-5, 105),
        ylim=(0, 105),  # room above 100 % for the markers
        title=title,
    )
    if ax.get_legend_handles_labels()[0]:  # no cell measured yet: no legend
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _write_atomically(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_results(output_dir: Path, cells: list[dict], header: dict, not_run: list[str]) -> None:
    """``results.json``, ``results.md`` and the Fig. 5 PNG in ``output_dir`` from the finished cells."""
    _write_atomically(
        output_dir / "results.json",
        json.dumps({"benchmark": header, "cells": cells, "not_run": not_run}, indent=2) + "\n",
    )
    title = f"lidea-benchmark: {header['task']}"
    lines = [
        f"# {title}",
        "",
        f"Evaluation: `lerobot-eval`, {header['eval_episodes']} episodes per cell, seeds "
        f"{header['eval_seeds'][0]}–{header['eval_seeds'][1]}; config fingerprint `{header['fingerprint']}`.",
        "",
        results_table(cells, header["stage_names"]) if cells else "No cell has finished yet.",
        "",
    ]
    claim = claim_check(cells)
    if claim:
        lines += [claim, ""]
    if not_run:
        lines += [f"Not run yet: {', '.join(not_run)}.", ""]
    lines += [f"![success against the share of robot demos]({PLOT_FILE})", ""]
    _write_atomically(output_dir / "results.md", "\n".join(lines))
    plot_robot_share(cells, output_dir / PLOT_FILE, title)
