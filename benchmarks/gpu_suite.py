"""One-GPU benchmark suite: the numbers to collect when a CUDA GPU is lent, in one JSON (≤ 8 min on one GPU).

    bash benchmarks/gpu_suite.sh --device=cuda --out=gpu_suite.json
    bash benchmarks/gpu_suite.sh --device=cpu --tiny --out=/tmp/suite.json     # smoke run, < 60 s

Keys (all finite, positive):
    distill_images_per_s        distillation training pairs/s (``bench_distill``: ViT-B/16 teacher + student,
                                bf16 on a GPU; ``--tiny``: the tiny preset, fp32)
    policy_train_step_s         paper preset training step (pre-processor + forward + backward + AdamW),
                                batch 2, 640x480 (``bench_policy.run_single``; ``--tiny``: tiny, 96x128)
    policy_chunk_latency_s      paper preset action chunk, batch 1, pre-processor included (same shapes)
    sparse_fwd_bwd_s            paper cloud encoder (``sparse.cloud_encoder``) forward + backward on 10 k
                                voxels (``--tiny``: 2 k voxels, tiny widths)
    filter_and_fill_frames_per_s  batched torch depth → workspace crop → voxels
                                (``geometry.voxel.depth_to_voxels_batched``), 8 frames of 640x480 per call
                                (``--tiny``: 2 of 96x128)
plus ``device``, ``tiny``, ``torch`` and ``seconds`` (wall time per section).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

BENCHMARKS = Path(__file__).resolve().parent


def _median_time(fn, device: str, repeats: int) -> float:
    """Median wall seconds of ``fn`` (one warm-up; CUDA synchronised), timed as ``bench_policy`` does."""
    import bench_policy

    return statistics.median(bench_policy._timed(fn, device, repeats))


def distill_images_per_s(tiny: bool) -> float:
    """``bench_distill``'s training pairs/s (bf16 where a GPU is visible)."""
    import bench_distill

    with tempfile.TemporaryDirectory() as work:
        row = bench_distill.bench(
            "tiny" if tiny else "vitb16", 1 if tiny else 10, 2 if tiny else None, Path(work)
        )
    return row["train_pairs_per_s"]


def policy_times(device: str, tiny: bool) -> tuple[float, float]:
    """(train step s, chunk latency s) of the paper preset (``--tiny``: the tiny preset on 96x128 frames)."""
    import bench_policy

    preset, hw, repeats = ("tiny", (96, 128), 1) if tiny else ("paper", (480, 640), 5)
    train = bench_policy.run_single(preset, "train", device, 2, repeats, hw)
    chunk = bench_policy.run_single(preset, "inference", device, 1, repeats, hw)
    return train["train_step_s"], chunk["chunk_latency_s"]


def sparse_fwd_bwd_s(device: str, tiny: bool) -> float:
    """Cloud encoder forward + backward on a wavy 5 mm sheet of 10 k (``--tiny``: 2 k) voxels."""
    import torch

    from lerobot_lidea.policy.sparse import SparseVoxels, cloud_encoder

    side = 45 if tiny else 100
    encoder = (cloud_encoder(32, 16, (16, 16, 32, 32)) if tiny else cloud_encoder()).to(device)
    x, y = torch.meshgrid(torch.arange(side), torch.arange(side), indexing="ij")
    z = (8 * torch.sin(x / 9.0) * torch.cos(y / 13.0)).long()
    coords = torch.stack([torch.zeros_like(x), x, y, z], -1).reshape(-1, 4).to(device)
    feats = (coords[:, 1:].float() * 0.005).requires_grad_(True)

    def step() -> None:
        out = encoder(SparseVoxels(coords, feats, batch_size=1))
        out.feats.square().mean().backward()

    return _median_time(step, device, 2 if tiny else 10)


def filter_and_fill_frames_per_s(device: str, tiny: bool) -> float:
    """Frames/s of the batched torch depth → voxels path on synthetic tilted-table depth."""
    import numpy as np
    import torch

    from lerobot_lidea.geometry.voxel import depth_to_voxels_batched

    batch, (height, width) = (2, (96, 128)) if tiny else (8, (480, 640))
    K = np.array([[0.9 * width, 0, width / 2], [0, 0.9 * width, height / 2], [0, 0, 1]])
    rows = torch.arange(height, dtype=torch.float32, device=device)[:, None].expand(height, width)
    depth = (0.7 + 0.4 * rows / height).expand(batch, height, width).contiguous()
    rgb = torch.randint(0, 256, (batch, height, width, 3), dtype=torch.uint8, device=device)

    def frames() -> None:
        depth_to_voxels_batched(depth, K, np.eye(4), (-2, -2, 0), (2, 2, 2), 0.005, rgb=rgb)

    return batch / _median_time(frames, device, 2 if tiny else 10)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--device", default="cuda", choices=["cuda", "cpu"])
    parser.add_argument("--tiny", action="store_true", help="tiny shapes and steps (a CPU smoke run)")
    parser.add_argument("--out", type=Path, required=True, help="JSON file to write")
    args = parser.parse_args()
    if args.device == "cpu":
        os.environ["CUDA_VISIBLE_DEVICES"] = ""  # bench_distill's trainer picks a visible GPU by itself
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    sys.path.insert(0, str(BENCHMARKS))
    import torch

    if args.device == "cuda" and not torch.cuda.is_available():
        raise SystemExit("--device=cuda but no CUDA GPU is visible")
    result: dict = {"device": torch.cuda.get_device_name() if args.device == "cuda" else "cpu"}
    result.update(tiny=args.tiny, torch=torch.__version__, seconds={})

    def section(name: str, fn, *fn_args) -> object:
        start = time.perf_counter()
        value = fn(*fn_args)
        result["seconds"][name] = round(time.perf_counter() - start, 2)
        return value

    result["distill_images_per_s"] = section("distill", distill_images_per_s, args.tiny)
    train, chunk = section("policy", policy_times, args.device, args.tiny)
    result.update(policy_train_step_s=train, policy_chunk_latency_s=chunk)
    result["sparse_fwd_bwd_s"] = section("sparse", sparse_fwd_bwd_s, args.device, args.tiny)
    result["filter_and_fill_frames_per_s"] = section(
        "filter_and_fill", filter_and_fill_frames_per_s, args.device, args.tiny
    )
    bad = [k for k, v in result.items() if isinstance(v, float) and not (math.isfinite(v) and v > 0)]
    if bad:
        raise SystemExit(f"non-finite or non-positive results: {bad}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
