"""``lidea-benchmark``: each cell's data, ``lerobot-train`` and ``lerobot-eval``, resumably.

    lidea-benchmark --config_path=configs/benchmark_sim.yaml --output_dir=outputs/benchmark \\
        [--cells=robot_10,lidea_10r_40h] [--eval_seed=100000] [--eval_episodes=50] [--policy.device=cuda]

Every cell is evaluated on the same seeds (``eval_seed`` .. ``eval_seed + eval_episodes - 1``). Rerunning the
same command skips finished cells and redoes an interrupted one; results: ``<output_dir>/results.json``,
``results.md`` and ``fig5_robot_share.png``. Cells and presets: docs/benchmark.md.
"""

from __future__ import annotations

import logging
import sys

import draccus
from draccus.utils import DecodingError

from lerobot_lidea.benchmark.config import BenchmarkConfig, UsageError
from lerobot_lidea.benchmark.runner import Benchmark

PROG = "lidea-benchmark"
USAGE_EXIT_CODE = 2


def main(argv: list[str] | None = None) -> None:
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    try:
        cfg = draccus.parse(BenchmarkConfig, args=argv, prog=PROG)
        benchmark = Benchmark(cfg)
        results = benchmark.run()
    except (UsageError, DecodingError) as error:
        print(f"{PROG}: error: {error}", file=sys.stderr, flush=True)
        raise SystemExit(USAGE_EXIT_CODE) from None
    print(f"results: {results}")
    print(f"table:   {results.with_name('results.md')}")


if __name__ == "__main__":
    main()
