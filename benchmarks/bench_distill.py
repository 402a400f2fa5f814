"""Distillation throughput: pairs (images) per second per device for the tiny and ViT-B/16 presets.

One "image" is one training pair: the teacher encodes the full teacher-domain frame and the student runs
forward and backward on all its crops (2 globals + N locals); losses and the optimiser step are included. The
ViT-B/16 teacher is randomly initialised from the released architecture (no download), so the script runs
offline. Data loading is timed separately (views per second in one process; real runs use ``num_workers``
processes per device).

    python benchmarks/bench_distill.py                       # tiny + vitb16, few steps
    python benchmarks/bench_distill.py --presets vitb16 --steps 20 --batch-size 64   # on a GPU
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import draccus
import torch
from transformers import DINOv3ViTConfig, DINOv3ViTModel

from lerobot_lidea.distill.config import DistillConfig
from lerobot_lidea.distill.encoders import make_tiny_dinov3
from lerobot_lidea.distill.synthetic_pairs import write_synthetic_pairs
from lerobot_lidea.distill.trainer import Distiller
from lerobot_lidea.vision.dinov3 import save_encoder

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
PRESETS = {
    # name: (preset file, pair image (height, width), CPU batch size)
    "tiny": ("distill_tiny.yaml", (64, 64), 16),
    "vitb16": ("distill_stage1_vitb16.yaml", (288, 512), 2),
}


def random_vitb16(path: Path) -> Path:
    """Released DINOv3 ViT-B/16 architecture (4 registers, LayerScale 1e-5, no key bias), random weights."""
    config = DINOv3ViTConfig(
        hidden_size=768,
        num_hidden_layers=12,
        num_attention_heads=12,
        intermediate_size=3072,
        num_register_tokens=4,
        layerscale_value=1e-5,
        key_bias=False,
    )
    save_encoder(DINOv3ViTModel(config), path)
    return path


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def bench(preset: str, steps: int, batch_size: int | None, work: Path) -> dict:
    config_file, (height, width), cpu_batch = PRESETS[preset]
    on_gpu = torch.cuda.is_available()
    batch = batch_size or (None if on_gpu else cpu_batch)
    teacher = make_tiny_dinov3(work / "teacher") if preset == "tiny" else random_vitb16(work / "teacher")
    pairs = write_synthetic_pairs(
        work / "pairs", n_episodes=1, n_frames=max(8, 2 * (batch or 64)), height=height, width=width
    )
    overrides = [
        f"--teacher={teacher}",
        "--pairs.repo_id=local/bench",
        f"--pairs.root={pairs}",
        f"--output_dir={work / 'run'}",
        f"--steps={steps + 10}",
        "--head.warmup_steps=0",  # time the full student update (phase 1)
        "--num_workers=0",
        f"--mixed_precision={'bf16' if on_gpu else 'fp32'}",
    ] + ([f"--batch_size={batch}"] if batch else [])
    cfg = draccus.parse(DistillConfig, config_path=CONFIGS / config_file, args=overrides)
    distiller = Distiller(cfg)
    device = distiller.accelerator.device

    loader_iter = iter(distiller.loader)
    start = time.perf_counter()
    batches = [next(loader_iter) for _ in range(2)]
    data_rate = 2 * cfg.batch_size / (time.perf_counter() - start)

    distiller.train_step(batches[0], 0)  # warm-up (allocations, kernels)
    _sync(device)
    start = time.perf_counter()
    for step in range(1, steps + 1):
        distiller.train_step(batches[step % 2], step)
    _sync(device)
    step_rate = steps * cfg.batch_size / (time.perf_counter() - start)
    return {
        "preset": preset,
        "device": torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu",
        "batch": cfg.batch_size,
        "crops": f"teacher {cfg.crops.teacher_size[0]}x{cfg.crops.teacher_size[1]}, "
        f"{cfg.crops.n_global}x{cfg.crops.global_size} + {cfg.crops.n_local}x{cfg.crops.local_size}",
        "precision": cfg.mixed_precision,
        "train_pairs_per_s": step_rate,
        "views_per_s_one_process": data_rate,
    }


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--presets", nargs="+", default=list(PRESETS), choices=list(PRESETS))
    parser.add_argument("--steps", type=int, default=3)
    parser.add_argument("--batch-size", type=int, default=None, help="default: preset (GPU) or small (CPU)")
    args = parser.parse_args()
    print(f"torch {torch.__version__}, threads {torch.get_num_threads()}")
    print("| preset | device | batch | crops | precision | train pairs/s | views/s (1 process) |")
    print("|---|---|---|---|---|---|---|")
    for preset in args.presets:
        with tempfile.TemporaryDirectory() as work:
            row = bench(preset, args.steps, args.batch_size, Path(work))
        print(
            f"| {row['preset']} | {row['device']} | {row['batch']} | {row['crops']} | {row['precision']} | "
            f"{row['train_pairs_per_s']:.2f} | {row['views_per_s_one_process']:.1f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
