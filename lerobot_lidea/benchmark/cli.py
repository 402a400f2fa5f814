"""``lidea-benchmark``: each cell's data, ``lerobot-train`` and ``lerobot-eval``, resumably.

    lidea-benchmark --config_path=configs/benchmark_sim.yaml --output_dir=outputs/benchmark \\
        [--cells=robot_10,lidea_10r_40h] [--eval_seed=100000] [--eval_episodes=50] [--policy.device=cuda]

Every cell is evaluated on the same seeds (``eval_seed`` .. ``eval_seed + eval_episodes - 1``). Rerunning the
same command skips finished cells and redoes an interrupted one; results: ``<output_dir>/results.json``,
``results.md`` and ``fig5_robot_share.png``. Cells and presets: docs/benchmark.md.
"""

from __future__ import annotations

import logging

import draccus

from lerobot_lidea.benchmark.config import BenchmarkConfig
from lerobot_lidea.benchmark.runner import Benchmark
from lerobot_lidea.utils.cli import command

PROG = "lidea-benchmark"


@command(PROG)
def main(argv: list[str] | None = None) -> None:
    """A user error (flag, file, output folder) ends with one `lidea-benchmark: error:` line, exit 2."""
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    cfg = draccus.parse(BenchmarkConfig, args=argv, prog=PROG)
    results = Benchmark(cfg).run()
    print(f"results: {results}")
    print(f"table:   {results.with_name('results.md')}")


if __name__ == "__main__":
    main()
