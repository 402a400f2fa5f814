"""``lidea-synthesize-pseudo --stage=1|2 --src=DIR --root=DIR ...``: build pseudo-robot pairs.

- ``--stage=1``: human demos (a ``lidea-convert`` dataset) -> HPP paired sequences at ``--root``
  (then ``lidea-convert hpp --src=<root>`` makes the stage-1 pair dataset);
- ``--stage=2``: robot demos with joints -> the stage-2 pair LeRobotDataset at ``--root``.

Resumable, parallel and shardable like ``lidea-convert`` (see docs/converters.md).
"""

from __future__ import annotations

import logging
from collections.abc import Sequence

import draccus

from lerobot_lidea.convert.dataset_job import DatasetConversionJob
from lerobot_lidea.convert.errors import BadInputError
from lerobot_lidea.convert.pipeline import ConversionJob, ConversionSummary, run_conversion
from lerobot_lidea.convert.stage1 import Stage1Job
from lerobot_lidea.convert.stage2 import RenderedRobotPairSource
from lerobot_lidea.convert.synthesis_config import SynthesizeConfig
from lerobot_lidea.utils.cli import command


def make_job(config: SynthesizeConfig) -> ConversionJob:
    if config.stage == 1:
        return Stage1Job(config)
    return DatasetConversionJob(config, RenderedRobotPairSource(config), name="synthesize-stage2")


def synthesize(config: SynthesizeConfig) -> ConversionSummary:
    """Run one synthesis stage (the Python entry point of ``lidea-synthesize-pseudo``)."""
    config.validate()
    return run_conversion(
        make_job(config),
        config.output_root,
        num_workers=config.num_workers,
        shard_index=config.shard_index,
        num_shards=config.num_shards,
        strict=config.strict,
        keep_shards=config.keep_shards,
    )


@command("lidea-synthesize-pseudo", (BadInputError, RuntimeError))
def main(argv: Sequence[str] | None = None) -> None:
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    config = draccus.parse(config_class=SynthesizeConfig, args=argv, prog="lidea-synthesize-pseudo")
    print(synthesize(config).format())


if __name__ == "__main__":
    main()
