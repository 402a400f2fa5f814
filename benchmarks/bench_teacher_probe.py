"""How much scene information a frozen DINOv3 encoder carries: linear probes on simulator frames.

For each encoder, every frame of a ``lidea-sim-demos`` dataset is encoded once (the full frame, ImageNet-
normalised); ridge regressions from (a) the CLS token and (b) the whole patch grid predict the robot's TCP
position and gripper width (``observation.state``) on held-out episodes. Reported: R^2 per target on the
test episodes (0 = the training mean), and the CLS cosine similarity between the frames of each test episode
(a random ViT's CLS barely changes across a sequence). The ridge strength is chosen on a validation split of
the training episodes, never on the test episodes.

    OMP_NUM_THREADS=1 python benchmarks/bench_teacher_probe.py --root=<dataset> --repo_id=local/demos \\
        --encoder random=<random-init folder> --encoder pretrained=<lidea-distill --stage=0 output>/encoder
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from tqdm import tqdm

from lerobot_lidea.dataset import contract
from lerobot_lidea.distill.encoders import load_teacher
from lerobot_lidea.vision.dinov3 import encode, imagenet_normalised

TARGETS = {"tcp.x": 0, "tcp.y": 1, "tcp.z": 2, "gripper.width": contract.STATE_DIM - 1}
RIDGE_ALPHAS = (1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0, 1e3)


def episode_range(text: str) -> list[int]:
    first, _, last = text.partition("-")
    return list(range(int(first), int(last or first) + 1))


def load_frames(root: str, repo_id: str, image_key: str) -> tuple[torch.Tensor, np.ndarray, np.ndarray]:
    """Images ``(N, 3, H, W)`` in [0, 1], states ``(N, STATE_DIM)`` and episode indices ``(N,)``."""
    dataset = LeRobotDataset(repo_id, root=root)
    images, states, episodes = [], [], []
    for index in tqdm(range(len(dataset)), desc="frames"):
        frame = dataset[index]
        images.append(frame[image_key])
        states.append(frame[contract.STATE_KEY].numpy())
        episodes.append(int(frame["episode_index"]))
    return torch.stack(images), np.stack(states), np.asarray(episodes)


@torch.inference_mode()
def features(encoder_path: str, images: torch.Tensor, batch_size: int = 64) -> tuple[np.ndarray, np.ndarray]:
    """CLS ``(N, D)`` and flattened patch grids ``(N, P * D)`` of every image."""
    model = load_teacher(encoder_path)
    cls, grids = [], []
    for start in range(0, len(images), batch_size):
        tokens = encode(model, imagenet_normalised(images[start : start + batch_size]))
        cls.append(tokens.cls.float().numpy())
        grids.append(tokens.patches.float().flatten(1).numpy())
    return np.concatenate(cls), np.concatenate(grids)


def ridge_fit(x: np.ndarray, y: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Standardised ridge regression; returns (mean, scale, weights with the bias last)."""
    mean, scale = x.mean(0), x.std(0) + 1e-8
    z = np.hstack([(x - mean) / scale, np.ones((len(x), 1))])
    gram = z.T @ z + alpha * len(x) * np.diag([1.0] * (z.shape[1] - 1) + [0.0])
    return mean, scale, np.linalg.solve(gram, z.T @ y)


def ridge_predict(model: tuple[np.ndarray, np.ndarray, np.ndarray], x: np.ndarray) -> np.ndarray:
    mean, scale, weights = model
    return np.hstack([(x - mean) / scale, np.ones((len(x), 1))]) @ weights


def r2(y: np.ndarray, prediction: np.ndarray, train_mean: np.ndarray) -> np.ndarray:
    """Per-column R^2 against the training mean (0 = predicting the training mean)."""
    return 1.0 - ((y - prediction) ** 2).sum(0) / ((y - train_mean) ** 2).sum(0)


def probe(x: np.ndarray, y: np.ndarray, train: np.ndarray, val: np.ndarray, test: np.ndarray) -> dict:
    """Ridge strength chosen on ``val`` (fit on ``train``), refit on train + val, scored on ``test``."""
    scores = {
        alpha: r2(
            y[val], ridge_predict(ridge_fit(x[train], y[train], alpha), x[val]), y[train].mean(0)
        ).mean()
        for alpha in RIDGE_ALPHAS
    }
    alpha = max(scores, key=scores.get)
    fit = train | val
    prediction = ridge_predict(ridge_fit(x[fit], y[fit], alpha), x[test])
    return {"alpha": alpha, "r2": r2(y[test], prediction, y[fit].mean(0)).tolist()}


def sequence_cls_similarity(cls: np.ndarray, episodes: np.ndarray, test_episodes: list[int]) -> list[float]:
    """Mean pairwise CLS cosine similarity within each test episode."""
    unit = cls / np.linalg.norm(cls, axis=1, keepdims=True)
    values = []
    for episode in test_episodes:
        rows = unit[episodes == episode]
        similarity = rows @ rows.T
        values.append(float(similarity[~np.eye(len(rows), dtype=bool)].mean()))
    return values


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", required=True, help="lidea-sim-demos dataset folder")
    parser.add_argument("--repo_id", default="local/demos")
    parser.add_argument("--image_key", default="observation.images.front")
    parser.add_argument("--encoder", action="append", required=True, help="NAME=PATH, repeatable")
    parser.add_argument("--train_episodes", default="0-29", help="probe fit, e.g. 0-29")
    parser.add_argument("--val_episodes", default="30-39", help="ridge-strength choice")
    parser.add_argument("--test_episodes", default="40-49", help="held out, scored")
    parser.add_argument("--out", type=Path, default=None, help="optional JSON of the results")
    args = parser.parse_args()
    torch.set_num_threads(1)

    images, states, episodes = load_frames(args.root, args.repo_id, args.image_key)
    split = {
        name: np.isin(episodes, episode_range(getattr(args, f"{name}_episodes")))
        for name in ("train", "val", "test")
    }
    test_episodes = episode_range(args.test_episodes)
    y = states[:, list(TARGETS.values())]
    results = {}
    for spec in args.encoder:
        name, _, path = spec.partition("=")
        start = time.perf_counter()
        cls, grid = features(path, images)
        similarity = sequence_cls_similarity(cls, episodes, test_episodes)
        results[name] = {
            "path": path,
            "cls_probe": probe(cls, y, split["train"], split["val"], split["test"]),
            "patch_grid_probe": probe(grid, y, split["train"], split["val"], split["test"]),
            "sequence_cls_cosine": {"mean": float(np.mean(similarity)), "min": float(np.min(similarity))},
            "encode_s": time.perf_counter() - start,
        }
    print(
        f"frames: {len(images)} ({int(split['train'].sum())} train, {int(split['val'].sum())} val, "
        f"{int(split['test'].sum())} test); targets {list(TARGETS)}"
    )
    header = " | ".join(f"R² {target}" for target in TARGETS)
    print(f"| encoder | features | {header} | CLS cosine within a test episode (mean / min) |")
    print("|---|---|" + "---:|" * len(TARGETS) + "---|")
    for name, result in results.items():
        for features_name in ("cls_probe", "patch_grid_probe"):
            scores = " | ".join(f"{value:.3f}" for value in result[features_name]["r2"])
            cosine = result["sequence_cls_cosine"]
            print(
                f"| {name} | {features_name.removesuffix('_probe')} | {scores} | "
                f"{cosine['mean']:.4f} / {cosine['min']:.4f} |"
            )
    if args.out:
        args.out.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
