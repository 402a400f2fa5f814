"""LIDEA policy benchmark: training-step time, inference latency per action chunk, peak memory, cloud sizes,
and what precomputed (cached) dense features save, for the tiny and the paper-scale presets.

Frames are synthetic contract observations (``tests/contract_fixtures.demo_frame``: a table seen from 0.9 m,
random colours) at the camera resolution given by ``--height/--width``; the paper preset uses a random-init
DINOv3 ViT-B/16 (same shapes and cost as the released weights). Every (preset, measurement) runs in a fresh
subprocess so that the reported peak memory is its own (CPU: peak RSS of the process; GPU: peak allocated).

    python benchmarks/bench_policy.py                      # both presets, CPU
    python benchmarks/bench_policy.py --device=cuda --presets paper
    python benchmarks/bench_policy.py --measurements inference --diffusion-policy   # + LeRobot's baseline

``--diffusion-policy`` adds LeRobot's own ``DiffusionPolicy`` in its default configuration (random-init
ResNet-18, 100 DDPM steps, horizon 64, 263 M parameters) on one full-size RGB camera + 10-D state, action 10;
one chunk (minutes on a CPU) instead of ``--repeats``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PRESETS = {"tiny": REPO / "configs" / "lidea_tiny.yaml", "paper": REPO / "configs" / "lidea_paper.yaml"}
VIT_B16 = {  # DINOv3 ViT-B/16 (dinov3-vitb16-pretrain-lvd1689m) shapes, random weights
    "hidden_size": 768,
    "num_hidden_layers": 12,
    "num_attention_heads": 12,
    "intermediate_size": 3072,
    "num_register_tokens": 4,
    "patch_size": 16,
    "layerscale_value": 1.0e-5,
}


def _synchronize(device: str) -> None:
    import torch

    if device.startswith("cuda"):
        torch.cuda.synchronize()


def _timed(fn, device: str, repeats: int, warmup: int = 1) -> list[float]:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        _synchronize(device)
        start = time.perf_counter()
        fn()
        _synchronize(device)
        times.append(time.perf_counter() - start)
    return times


def _peak_memory_mb(device: str) -> float:
    import torch

    if device.startswith("cuda"):
        return torch.cuda.max_memory_allocated() / 2**20
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def build(
    preset: str, device: str, num_frames: int, hw: tuple[int, int], overrides: Sequence[str] = ()
) -> tuple:
    """Seeded random-init policy of ``preset`` (``overrides``: extra draccus flags), its pre-processor and
    ``num_frames`` synthetic frames (``hw`` camera, robot and human alternate): (config, policy, preprocessor,
    frames)."""
    import draccus
    import numpy as np
    import torch
    from lerobot.configs.train import TrainPipelineConfig
    from lerobot.configs.types import FeatureType, PolicyFeature

    import lerobot_policy_lidea  # noqa: F401
    from lerobot_lidea.dataset import contract
    from lerobot_lidea.policy.modeling_lidea import LideaPolicy
    from lerobot_lidea.policy.processor_lidea import make_lidea_pre_post_processors

    sys.path.insert(0, str(REPO / "tests"))
    from contract_fixtures import demo_frame

    torch.manual_seed(0)
    overrides = [
        f"--policy.device={device}",
        "--dataset.repo_id=bench/synthetic",
        "--policy.color_jitter_p=0",
        *overrides,
    ]
    config = draccus.parse(TrainPipelineConfig, str(PRESETS[preset]), args=overrides).policy
    if preset == "paper":  # same shapes and cost as the released ViT-B/16, without downloading it
        config.vision_backbone, config.random_vision_config = "random-init", dict(VIT_B16)
    config.fit_action_range(None)  # no dataset here: the policy's own fallback (RISE-2's range), as before
    height, width = hw
    features = contract.demo_features(height, width)
    for key, spec in features.items():
        shape = tuple(spec["shape"])
        if key == contract.ACTION_KEY:
            config.output_features[key] = PolicyFeature(FeatureType.ACTION, shape)
        elif spec["dtype"] in ("image", "video"):
            config.input_features[key] = PolicyFeature(FeatureType.VISUAL, (shape[2], shape[0], shape[1]))
        else:
            config.input_features[key] = PolicyFeature(FeatureType.STATE, shape)

    def frame(i: int) -> dict:
        embodiment = contract.Embodiment.HUMAN if i % 2 else contract.Embodiment.ROBOT
        raw = demo_frame(embodiment, i % 3, height, width)
        item = {}
        for key, value in raw.items():
            if key == "task":
                continue
            array = np.array(value)  # the hand mask comes as a PIL image
            tensor = torch.as_tensor(array if array.ndim != 2 else array[..., None])
            if key in (contract.rgb_key(), contract.hand_mask_key()):
                tensor = tensor.permute(2, 0, 1).float() / 255.0
            elif key == contract.depth_key():
                tensor = tensor.permute(2, 0, 1).float()  # millimetres, as LeRobotDataset returns it
            item[key] = tensor
        item[contract.ACTION_KEY] = item[contract.STATE_KEY].expand(config.chunk_size, -1).clone()
        item["index"] = torch.tensor(i)
        return item

    policy = LideaPolicy(config).to(device)
    preprocessor, _ = make_lidea_pre_post_processors(config)
    return config, policy, preprocessor, [frame(i) for i in range(num_frames)]


def run_single(preset: str, measurement: str, device: str, batch_size: int, repeats: int, hw: tuple) -> dict:
    """One measurement in this process: "inference" (B=1) or "train" (live and cached dense features)."""
    import torch

    from lerobot_lidea.dataset import contract
    from lerobot_lidea.policy.feature_cache import precompute_dense_features
    from lerobot_lidea.policy.processor_lidea import make_dense_features_step, make_lidea_pre_post_processors

    baseline_memory_mb = _peak_memory_mb(device)  # interpreter + libraries, before any model exists
    batch_size = 1 if measurement == "inference" else batch_size
    config, policy, preprocessor, frames = build(preset, device, batch_size, hw)
    raw_batch = torch.utils.data.default_collate(frames)
    result = {"preset": preset, "measurement": measurement, "device": device, "batch_size": batch_size}
    result["trainable_params_M"] = sum(p.numel() for p in policy.parameters()) / 1e6

    if measurement == "inference":
        observation = {k: v for k, v in raw_batch.items() if k.startswith("observation.")}
        policy.eval()
        processed = preprocessor(observation)
        result["points_per_cloud"] = float(processed[contract.POINTCLOUD_MASK_KEY].sum(1).float().mean())
        pre = _timed(lambda: preprocessor(observation), device, repeats)
        model = _timed(lambda: policy.predict_action_chunk(processed), device, repeats)
        total = _timed(lambda: policy.predict_action_chunk(preprocessor(observation)), device, repeats)
        cpu_start = time.process_time()  # this process's CPU time: what load from other jobs does not inflate
        for _ in range(repeats):
            policy.predict_action_chunk(preprocessor(observation))
        result.update(
            preprocess_s=statistics.median(pre),
            model_s=statistics.median(model),
            chunk_latency_s=statistics.median(total),
            chunk_cpu_s=(time.process_time() - cpu_start) / repeats,
        )
    else:
        # live features (ViT every step) vs cached features, interleaved in one process so that load on a
        # shared machine hits both alike; colour jitter is off in both (jittered samples are encoded live)
        cache_root = Path(tempfile.mkdtemp()) / "features"
        precompute_dense_features(
            _FramesDataset(frames), make_dense_features_step(config, training=False), cache_root
        )
        cached_config = dataclasses.replace(config, dense_feature_cache=str(cache_root))
        preprocessors = {"live": preprocessor, "cached": make_lidea_pre_post_processors(cached_config)[0]}
        optimizer = torch.optim.AdamW(policy.parameters(), lr=1e-4)
        policy.train()
        stats = {}

        def step(pipeline) -> None:
            loss, info = policy.forward(pipeline(raw_batch))
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            stats.update(info)

        times = {"live": [], "cached": [], "pre_live": [], "pre_cached": []}
        for pipeline in preprocessors.values():
            step(pipeline)  # warm-up
        for _ in range(repeats):
            for name, pipeline in preprocessors.items():
                times[name] += _timed(lambda pipeline=pipeline: step(pipeline), device, 1, warmup=0)
                times[f"pre_{name}"] += _timed(
                    lambda pipeline=pipeline: pipeline(raw_batch), device, 1, warmup=0
                )
        processed = preprocessor(raw_batch)
        result.update(
            train_step_s=statistics.median(times["live"]),
            train_step_cached_s=statistics.median(times["cached"]),
            preprocess_s=statistics.median(times["pre_live"]),
            preprocess_cached_s=statistics.median(times["pre_cached"]),
            points_per_cloud=float(processed[contract.POINTCLOUD_MASK_KEY].sum(1).float().mean()),
            voxels_per_sample=stats["voxels_per_sample"],
            tokens_per_sample=stats["tokens_per_sample"],
        )
    result["peak_memory_MiB"] = _peak_memory_mb(device)
    result["baseline_memory_MiB"] = baseline_memory_mb
    return result


def run_diffusion_policy(device: str, repeats: int, hw: tuple[int, int]) -> dict:
    """LeRobot's ``DiffusionPolicy``, default configuration (random init), one ``hw`` RGB camera + 10-D state,
    10-D action: latency of the first ``select_action`` after ``reset`` (= one action chunk)."""
    import torch
    from lerobot.configs.types import FeatureType, PolicyFeature
    from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig
    from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy

    baseline_memory_mb = _peak_memory_mb(device)
    torch.manual_seed(0)
    height, width = hw
    config = DiffusionConfig(
        device=device,
        pretrained_backbone_weights=None,  # random init: no torchvision download
        input_features={
            "observation.image": PolicyFeature(FeatureType.VISUAL, (3, height, width)),
            "observation.state": PolicyFeature(FeatureType.STATE, (10,)),
        },
        output_features={"action": PolicyFeature(FeatureType.ACTION, (10,))},
    )
    policy = DiffusionPolicy(config).to(device).eval()
    observation = {
        "observation.image": torch.rand(1, 3, height, width, device=device),
        "observation.state": torch.rand(1, 10, device=device),
    }

    def chunk() -> None:
        policy.reset()
        policy.select_action(dict(observation))

    times = _timed(chunk, device, repeats, warmup=0)  # minutes per chunk on a CPU; nothing to warm up
    return {
        "preset": "DiffusionPolicy",
        "measurement": "inference",
        "device": device,
        "batch_size": 1,
        "trainable_params_M": sum(p.numel() for p in policy.parameters()) / 1e6,
        "chunk_latency_s": statistics.median(times),
        "chunk_actions": config.horizon,
        "denoising_steps": config.num_inference_steps or config.num_train_timesteps,
        "peak_memory_MiB": _peak_memory_mb(device),
        "baseline_memory_MiB": baseline_memory_mb,
    }


class _FramesDataset:
    """The minimum of a LeRobotDataset that ``precompute_dense_features`` reads."""

    repo_id = "bench/synthetic"

    def __init__(self, frames: list[dict]):
        self.frames = frames
        self.meta = type("Meta", (), {"total_frames": len(frames)})()

    def __len__(self) -> int:
        return len(self.frames)

    def __getitem__(self, i: int) -> dict:
        return self.frames[i]


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--presets", nargs="+", default=["tiny", "paper"], choices=sorted(PRESETS))
    parser.add_argument("--device", default="cpu")
    parser.add_argument(
        "--measurements", nargs="+", default=["inference", "train"], choices=["inference", "train"]
    )
    parser.add_argument("--diffusion-policy", action="store_true", help="add LeRobot's DiffusionPolicy row")
    parser.add_argument("--train-batch", type=int, default=None, help="default: 8 tiny, 2 paper")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--single", nargs=2, metavar=("PRESET", "MEASUREMENT"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    hw = (args.height, args.width)
    if args.single:
        preset, measurement = args.single
        batch = args.train_batch or (8 if preset == "tiny" else 2)
        if preset == "DiffusionPolicy":
            print(json.dumps(run_diffusion_policy(args.device, args.repeats, hw)))
        else:
            print(json.dumps(run_single(preset, measurement, args.device, batch, args.repeats, hw)))
        return
    results = []
    runs = [(preset, measurement) for preset in args.presets for measurement in args.measurements]
    for preset, measurement in runs + ([("DiffusionPolicy", "inference")] if args.diffusion_policy else []):
        command = [sys.executable, __file__, "--single", preset, measurement, f"--device={args.device}"]
        repeats = 1 if preset == "DiffusionPolicy" else args.repeats  # one chunk takes minutes on a CPU
        command += [f"--repeats={repeats}", f"--height={args.height}", f"--width={args.width}"]
        if args.train_batch:
            command.append(f"--train-batch={args.train_batch}")
        run = subprocess.run(command, capture_output=True, text=True)
        if run.returncode:
            raise RuntimeError(f"{' '.join(command)} failed:\n{run.stderr[-3000:]}")
        results.append(json.loads(run.stdout.strip().splitlines()[-1]))
        print(json.dumps(results[-1]), flush=True)
    print(f"\nmedians of {args.repeats} runs, device {args.device}, camera {args.height}x{args.width}")
    print(
        "| preset | batch | train step (s) | with cached features (s) | pre-processor live / cached (s) "
        "| points/cloud | voxels/sample | tokens/sample | peak memory (MiB; after imports) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in (r for r in results if r["measurement"] == "train"):
        print(
            f"| {r['preset']} | {r['batch_size']} | {r['train_step_s']:.2f} | {r['train_step_cached_s']:.2f} "
            f"| {r['preprocess_s']:.2f} / {r['preprocess_cached_s']:.2f} | {r['points_per_cloud']:.0f} "
            f"| {r['voxels_per_sample']:.0f} | {r['tokens_per_sample']:.0f} | {r['peak_memory_MiB']:.0f}; "
            f"{r['baseline_memory_MiB']:.0f} |"
        )
    print(
        "\n| preset | chunk latency, B=1 (s) | of which pre-processor (s) | model only (s) "
        "| chunk CPU time (s) | peak memory (MiB; after imports) |"
    )
    print("|---|---|---|---|---|---|")
    for r in (r for r in results if r["measurement"] == "inference"):
        parts = [f"{r[key]:.3f}" if key in r else "-" for key in ("preprocess_s", "model_s", "chunk_cpu_s")]
        print(
            f"| {r['preset']} | {r['chunk_latency_s']:.3f} | {' | '.join(parts)} "
            f"| {r['peak_memory_MiB']:.0f}; {r['baseline_memory_MiB']:.0f} |"
        )


if __name__ == "__main__":
    main()
