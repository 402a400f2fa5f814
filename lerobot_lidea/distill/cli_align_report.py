"""``lidea-align-report``: sequence-similarity curves (PNG + JSON) and patch PCA of a distilled encoder.

Example::

    lidea-align-report --teacher=facebook/dinov3-vitb16-pretrain-lvd1689m
    --student=outputs/distill_stage1/encoder \\
        --pairs.repo_id=local/pairs --pairs.root=outputs/pairs --output_dir=outputs/align_stage1
"""

from __future__ import annotations

import json

import draccus
from lerobot.utils.utils import init_logging

from lerobot_lidea.distill.align_report import AlignReportConfig, run_report
from lerobot_lidea.utils.cli import command


@command("lidea-align-report")
def main(argv: list[str] | None = None) -> None:
    init_logging()
    cfg = draccus.parse(AlignReportConfig, args=argv)
    report = run_report(cfg)
    print(json.dumps(report["summary"], indent=2))
    print(f"report written to {cfg.output_dir}")


if __name__ == "__main__":
    main()
