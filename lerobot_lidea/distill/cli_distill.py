"""``lidea-distill``: stage-1 (human -> pseudo-robot) or stage-2 (pseudo -> real robot) feature distillation.

Examples::

    lidea-distill --config_path=configs/distill_tiny.yaml --teacher=outputs/tiny_dinov3 \\
        --pairs.repo_id=local/pairs --pairs.root=outputs/pairs --output_dir=outputs/distill_stage1
    accelerate launch --multi_gpu --num_processes=8 -m lerobot_lidea.distill.cli_distill \\
        --config_path=configs/distill_stage1_vitb16.yaml --pairs.repo_id=... --output_dir=...
    ACCELERATE_USE_CPU=1 torchrun --nproc_per_node=2 -m lerobot_lidea.distill.cli_distill ...  # CPU processes
"""

from __future__ import annotations

import draccus
from accelerate import PartialState
from lerobot.utils.utils import init_logging

from lerobot_lidea.distill.config import DistillConfig
from lerobot_lidea.distill.trainer import train
from lerobot_lidea.utils.cli import command


@command("lidea-distill")
def main(argv: list[str] | None = None) -> None:
    init_logging()
    cfg = draccus.parse(DistillConfig, args=argv)
    encoder_dir = train(cfg)
    if PartialState().is_main_process:
        print(f"encoder written to {encoder_dir}")


if __name__ == "__main__":
    main()
