"""``lidea-push-encoder DIR --repo_id=user/name``: publish a distilled encoder with a generated model card.

``DIR`` is a ``lidea-distill`` output directory (or its ``encoder/`` folder). ``--dry_run=true`` only writes
``README.md`` (works offline); ``--align_report=.../align_report.json`` adds the alignment metrics to
the card.
"""

from __future__ import annotations

import sys

import draccus

from lerobot_lidea.distill.push_encoder import PushEncoderConfig, push_encoder
from lerobot_lidea.utils.cli import command


@command("lidea-push-encoder")
def main(argv: list[str] | None = None) -> None:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and not argv[0].startswith("-"):
        argv = [f"--path={argv[0]}", *argv[1:]]  # positional DIR
    cfg = draccus.parse(PushEncoderConfig, args=argv)
    result = push_encoder(cfg)
    print(f"model card written to {result}" if cfg.dry_run else f"uploaded: {result}")


if __name__ == "__main__":
    main()
