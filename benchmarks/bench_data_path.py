"""The training data path against the step: LeRobot's loader (row vs column query), pre-processor, update.

    python benchmarks/bench_data_path.py --root=<demo dataset> --repo_id=local/stack50 \
        --cloud_cache=<folder> [-- <train flags>]

Measured in one process, one thread, side by side on the same frames:
- ``loader (row query)``: ``LeRobotDataset[i]`` with LeRobot 0.6.1's own delta query (decodes every image
  of the chunk's rows);
- ``loader (column query)``: the same with the backport of LeRobot 0.7's column-pruned query
  (:mod:`lerobot_lidea.dataset.lerobot_backports`, what ``lerobot-train`` uses with this plugin);
- ``pre-processor``: the policy's pre-processor (filter-and-fill + dense features) per frame, batched, with
  the hybrid cloud computed live and read from the hybrid-cloud cache ``--cloud_cache`` (built there first
  if the folder does not exist; :mod:`lerobot_lidea.processors.cloud_cache`); the two give identical clouds;
- ``update``: forward + backward + AdamW step of the model on pre-processed batches.
Figures are milliseconds per sample; the loader is in ``num_workers`` processes in ``lerobot-train``, the rest
in the training process, so the step rate is bounded by 1 / (pre-processor + update) per sample.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import torch
from lerobot.datasets import LeRobotDataset, dataset_reader
from lerobot.datasets.factory import make_dataset
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot.utils.constants import ACTION
from train_config import dataset_parser, train_config

import lerobot_policy_lidea  # noqa: F401  (registers the plugin and installs the backport)
from lerobot_lidea.dataset import contract, lerobot_backports
from lerobot_lidea.policy.processor_lidea import make_filter_and_fill_step, make_lidea_pre_post_processors
from lerobot_lidea.processors.cloud_cache import build_hybrid_cloud_cache


def seconds_per_item(dataset, indices: list[int]) -> float:
    dataset[indices[0]]
    start = time.perf_counter()
    for index in indices:
        dataset[index]
    return (time.perf_counter() - start) / len(indices)


def main() -> None:
    parser = dataset_parser(__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=64)
    parser.add_argument("--batch_size", type=int, default=16)
    parser.add_argument("--updates", type=int, default=10)
    parser.add_argument(
        "--cloud_cache", type=Path, required=True, help="hybrid-cloud cache (built if absent)"
    )
    parser.add_argument("--cache_workers", type=int, default=1, help="processes building the cache")
    args, overrides = parser.parse_known_args()
    torch.set_num_threads(1)
    cfg = train_config(args, overrides)
    dataset = make_dataset(cfg)
    generator = torch.Generator().manual_seed(0)
    indices = torch.randint(0, len(dataset), (args.samples,), generator=generator).tolist()

    column = seconds_per_item(dataset, indices)
    dataset_reader.DatasetReader._query_hf_dataset = lerobot_backports.LEROBOT_QUERY
    row = seconds_per_item(dataset, indices)
    dataset_reader.DatasetReader._query_hf_dataset = lerobot_backports._query_hf_dataset_by_column

    build_s = None
    if not args.cloud_cache.exists():
        start = time.perf_counter()
        step = make_filter_and_fill_step(cfg.policy, training=False)
        full = LeRobotDataset(cfg.dataset.repo_id, root=cfg.dataset.root)
        build_hybrid_cloud_cache(full, step, args.cloud_cache, num_workers=args.cache_workers)
        build_s = time.perf_counter() - start

    policy = make_policy(cfg.policy, ds_meta=dataset.meta)
    preprocessor, _ = make_pre_post_processors(cfg.policy, dataset_stats=dataset.meta.stats)
    cached_config = dataclasses.replace(cfg.policy, hybrid_cloud_cache=str(args.cloud_cache))
    cached_preprocessor, _ = make_lidea_pre_post_processors(
        cached_config, dataset_stats=dataset.meta.stats, dataset_meta=dataset.meta
    )
    loader = iter(
        torch.utils.data.DataLoader(dataset, batch_size=args.batch_size, shuffle=True, generator=generator)
    )
    batches = [next(loader) for _ in range(3)]

    def seconds_per_sample(pipeline) -> tuple[float, list[dict]]:
        with torch.no_grad():
            pipeline(dict(batches[0]))
            start = time.perf_counter()
            outputs = [pipeline(dict(batch)) for batch in batches]
        return (time.perf_counter() - start) / (len(batches) * args.batch_size), outputs

    pre, processed = seconds_per_sample(preprocessor)
    pre_cached, processed_cached = seconds_per_sample(cached_preprocessor)
    for live, cached in zip(processed, processed_cached, strict=True):
        for key in (contract.POINTCLOUD_KEY, contract.POINTCLOUD_MASK_KEY):
            assert torch.equal(live[key], cached[key]), f"cached {key} differs from the live one"

    optimizer = torch.optim.AdamW(policy.parameters(), lr=cfg.policy.optimizer_lr)
    voxels = []

    def update(batch):
        loss, stats = policy.forward(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        voxels.append(stats["voxels_per_sample"])

    update(processed[0])
    start = time.perf_counter()
    for step in range(args.updates):
        update(processed[step % len(processed)])
    step_s = (time.perf_counter() - start) / args.updates

    print(f"config: {args.config_path} {' '.join(overrides)}; {ACTION} chunk {cfg.policy.chunk_size}")
    print(f"voxels per sample: {sum(voxels) / len(voxels):.0f}")
    print("| stage | ms per sample |\n|---|---:|")
    print(f"| loader, LeRobot 0.6.1 row query | {row * 1e3:.1f} |")
    print(f"| loader, column query (backport) | {column * 1e3:.1f} |")
    print(f"| pre-processor, live filter-and-fill (+ dense features) | {pre * 1e3:.1f} |")
    print(f"| pre-processor, hybrid-cloud cache (+ dense features) | {pre_cached * 1e3:.1f} |")
    update = step_s / args.batch_size
    print(f"| update (forward + backward + AdamW), batch {args.batch_size} | {update * 1e3:.1f} |")
    print(f"loader speed-up {row / column:.1f}x; update {step_s:.3f} s per batch of {args.batch_size}")
    print(
        f"samples/s: loader {1 / column:.0f} per worker; training process (pre-processor + update) "
        f"{1 / (pre + update):.1f} live, {1 / (pre_cached + update):.1f} cached; "
        f"update alone {1 / update:.1f}"
    )
    if build_s is not None:
        frames = dataset.meta.total_frames
        print(
            f"cache built in {build_s:.0f} s ({frames / build_s:.0f} frames/s, {args.cache_workers} workers)"
        )


if __name__ == "__main__":
    main()
