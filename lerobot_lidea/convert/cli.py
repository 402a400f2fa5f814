"""``lidea-convert <dataset> --src=DIR --repo_id=... --root=...``: datasets -> LIDEA LeRobotDatasets.

The first argument picks the converter (``dexycb``, ``taco``, ``oakink``, ``oakink2``, ``human-rgbd``,
``hpp``, ``robot``); the rest are draccus options of that converter's config (``--help`` lists them). The
command is resumable (rerun it after an interruption), parallel (``--num_workers``) and shardable
(``--shard_index``, ``--num_shards``; a final run without ``--shard_index`` merges); see docs/converters.md.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Sequence

import draccus

from lerobot_lidea.convert import sources  # noqa: F401  (registers the subcommands)
from lerobot_lidea.convert.config import ConvertConfig
from lerobot_lidea.convert.dataset_job import DatasetConversionJob
from lerobot_lidea.convert.errors import BadInputError
from lerobot_lidea.convert.mano import ManoUnavailableError
from lerobot_lidea.convert.pipeline import ConversionSummary, run_conversion
from lerobot_lidea.convert.sources.base import Source
from lerobot_lidea.utils.cli import command

# Errors of the input or the output folder the user fixes (printed as one error line, exit code 2).
CONVERT_USER_ERRORS = (BadInputError, ManoUnavailableError, RuntimeError)


def convert(config: ConvertConfig, source: Source | None = None) -> ConversionSummary:
    """Run one converter (the Python entry point of ``lidea-convert``); ``source`` replaces the configured
    reader, e.g. to inject a MANO layer (``TacoSource(config, mano_fn=...)``)."""
    config.validate()
    return run_conversion(
        DatasetConversionJob(config, source),
        config.output_root,
        num_workers=config.num_workers,
        shard_index=config.shard_index,
        num_shards=config.num_shards,
        strict=config.strict,
        keep_shards=config.keep_shards,
    )


def parse_subcommand(argv: Sequence[str], registry: type[draccus.ChoiceRegistry], prog: str):
    """draccus has no positional subcommands: ``argv[0]`` picks the config class, draccus parses the rest."""
    choices = sorted(registry.get_known_choices())
    usage = f"usage: {prog} {{{','.join(choices)}}} [--option=value ...] (--help after the name)"
    if argv and argv[0] in ("-h", "--help"):
        print(usage)
        raise SystemExit(0)
    if not argv or argv[0].startswith("-"):
        raise SystemExit(f"the first argument must name the dataset; {usage}")
    name, *rest = argv
    if name not in choices:
        raise SystemExit(f"unknown dataset {name!r}; choose one of {', '.join(choices)}")
    return draccus.parse(config_class=registry.get_choice_class(name), args=rest, prog=f"{prog} {name}")


@command("lidea-convert", CONVERT_USER_ERRORS)
def main(argv: Sequence[str] | None = None) -> None:
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(message)s")
    config = parse_subcommand(sys.argv[1:] if argv is None else argv, ConvertConfig, "lidea-convert")
    print(convert(config).format())


if __name__ == "__main__":
    main()
