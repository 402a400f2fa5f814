"""Cluster-scale conversion with datatrove (``pip install 'lerobot_policy_lidea[cluster]'``), the way
LeRobot's own large-dataset ports run on SLURM: one job array converts the shards, a dependent job merges::

    python -m lerobot_lidea.convert.cluster --tasks=512 --workers=64 --partition=cpu --cpus_per_task=4 \\
        --logs_dir=/scratch/logs --job_name=dexycb -- \\
        dexycb --src=/data/dexycb --repo_id=me/dexycb_lidea --root=/scratch/dexycb_lidea

Everything after ``--`` is a ``lidea-convert`` command (or ``synthesize`` followed by
``lidea-synthesize-pseudo`` options). Shard ``rank`` of ``tasks`` converts the episodes ``i`` with
``i % tasks == rank`` into ``<root>.shards/`` (resumable: a re-submitted task skips finished episodes); the
merge job then writes ``<root>``. ``--local=true`` runs the same pipeline with datatrove's local executor.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Sequence

import draccus

from lerobot_lidea.convert.cli import CONVERT_USER_ERRORS, convert, parse_subcommand
from lerobot_lidea.convert.cli_synthesize import synthesize
from lerobot_lidea.convert.config import ConvertConfig
from lerobot_lidea.convert.pipeline import ConversionSummary
from lerobot_lidea.convert.synthesis_config import SynthesizeConfig
from lerobot_lidea.utils.cli import command

SYNTHESIZE = "synthesize"


def parse_command(command: Sequence[str]) -> ConvertConfig:
    """A ``lidea-convert`` command line, or ``synthesize`` + ``lidea-synthesize-pseudo`` options -> config."""
    if command and command[0] == SYNTHESIZE:
        return draccus.parse(
            config_class=SynthesizeConfig, args=list(command[1:]), prog="lidea-synthesize-pseudo"
        )
    return parse_subcommand(command, ConvertConfig, "lidea-convert")


def run_command(
    command: Sequence[str], shard_index: int | None = None, num_shards: int = 1
) -> ConversionSummary:
    """Run ``command`` for shard ``shard_index`` of ``num_shards``, or merge when ``shard_index`` is None."""
    config = dataclasses.replace(
        parse_command(command), shard_index=shard_index, num_shards=num_shards, num_workers=1
    )
    return synthesize(config) if isinstance(config, SynthesizeConfig) else convert(config)


def make_executors(command: Sequence[str], args: argparse.Namespace):
    """(shard executor, merge executor) for datatrove; the merge depends on every shard task."""
    from datatrove.executor import LocalPipelineExecutor
    from datatrove.executor.slurm import SlurmPipelineExecutor

    from lerobot_lidea.convert.cluster_steps import ConvertShard, MergeShards

    logs = f"{args.logs_dir}/{args.job_name}"
    shard_step, merge_step = ConvertShard(command), MergeShards(command, args.tasks)
    if args.local:
        shards = LocalPipelineExecutor(
            [shard_step], tasks=args.tasks, workers=args.workers, logging_dir=f"{logs}/shards"
        )
        return shards, LocalPipelineExecutor(
            [merge_step], tasks=1, logging_dir=f"{logs}/merge", depends=shards
        )
    slurm = {
        "partition": args.partition,
        "cpus_per_task": args.cpus_per_task,
        "time": args.time,
        "sbatch_args": {"mem-per-cpu": args.mem_per_cpu},
    }
    shards = SlurmPipelineExecutor(
        [shard_step],
        tasks=args.tasks,
        workers=args.workers,
        job_name=f"{args.job_name}_shards",
        logging_dir=f"{logs}/shards",
        **slurm,
    )
    merge = SlurmPipelineExecutor(
        [merge_step],
        tasks=1,
        job_name=f"{args.job_name}_merge",
        logging_dir=f"{logs}/merge",
        depends=shards,
        **slurm,
    )
    return shards, merge


@command("lerobot_lidea.convert.cluster", CONVERT_USER_ERRORS)
def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--tasks", type=int, required=True, help="number of shards (SLURM array tasks)")
    parser.add_argument("--workers", type=int, default=-1, help="shards running at once (-1: all)")
    parser.add_argument("--partition", default=None, help="SLURM partition (a CPU one)")
    parser.add_argument("--cpus_per_task", type=int, default=4)
    parser.add_argument("--mem_per_cpu", default="1950M")
    parser.add_argument("--time", default="08:00:00")
    parser.add_argument("--logs_dir", default="logs")
    parser.add_argument("--job_name", default="lidea_convert")
    parser.add_argument("--local", type=lambda v: v.lower() == "true", default=False)
    parser.add_argument("command", nargs=argparse.REMAINDER, help="-- then the lidea-convert command")
    args = parser.parse_args(argv)
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    parse_command(command)  # fail here, not in the jobs, on a bad command
    try:
        _, merge = make_executors(command, args)
    except ImportError as error:
        raise SystemExit(
            f"{error}: install the cluster extra, pip install 'lerobot_policy_lidea[cluster]'"
        ) from None
    merge.run()  # runs (or submits) the shard executor it depends on first


if __name__ == "__main__":
    main()
