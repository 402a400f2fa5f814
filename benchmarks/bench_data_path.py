"""The training data path against the step: LeRobot's loader (row vs column query), pre-processor, update.

    python benchmarks/bench_data_path.py --root=<demo dataset> --repo_id=local/stack50 [-- <train flags>]

Measured in one process, one thread, side by side on the same frames:
- ``loader (row query)``: ``LeRobotDataset[i]`` with LeRobot 0.6.1's own delta query (decodes every image
  of the chunk's rows);
- ``loader (column query)``: the same with the backport of LeRobot 0.7's column-pruned query
  (:mod:`lerobot_lidea.dataset.lerobot_backports`, what ``lerobot-train`` uses with this plugin);
- ``pre-processor``: the policy's pre-processor (filter-and-fill + dense features) per frame, batched;
- ``update``: forward + backward + AdamW step of the model on pre-processed batches.
Figures are seconds per sample; the loader is in ``num_workers`` processes in ``lerobot-train``, the rest in
the training process.
"""

from __future__ import annotations

import time

import torch
from lerobot.datasets import dataset_reader
from lerobot.datasets.factory import make_dataset
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot.utils.constants import ACTION
from train_config import dataset_parser, train_config

import lerobot_policy_lidea  # noqa: F401  (registers the plugin and installs the backport)
from lerobot_lidea.dataset import lerobot_backports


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

    policy = make_policy(cfg.policy, ds_meta=dataset.meta)
    preprocessor, _ = make_pre_post_processors(cfg.policy, dataset_stats=dataset.meta.stats)
    loader = iter(
        torch.utils.data.DataLoader(dataset, batch_size=args.batch_size, shuffle=True, generator=generator)
    )
    batches = [next(loader) for _ in range(3)]
    with torch.no_grad():
        preprocessor(dict(batches[0]))
        start = time.perf_counter()
        processed = [preprocessor(dict(batch)) for batch in batches]
        pre = (time.perf_counter() - start) / (len(batches) * args.batch_size)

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
    print(f"| pre-processor (filter-and-fill + dense features) | {pre * 1e3:.1f} |")
    update_ms = step_s / args.batch_size * 1e3
    print(f"| update (forward + backward + AdamW), batch {args.batch_size} | {update_ms:.1f} |")
    print(f"loader speed-up {row / column:.1f}x; update {step_s:.3f} s per batch of {args.batch_size}")


if __name__ == "__main__":
    main()
