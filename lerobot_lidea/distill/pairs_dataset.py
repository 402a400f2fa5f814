"""Reading contract pair datasets (``contract.pair_features``) for distillation, with reproducible views.

Items are addressed by ``(epoch, index)`` (yielded by :class:`EpochSampler`) so that each sample's crops are a
pure function of ``(seed, epoch, index)``: runs are reproducible for any number of data-loader workers and a
resumed run sees exactly the views of the uninterrupted one.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import torch
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from torch.utils.data import Dataset, Sampler

from lerobot_lidea.dataset import contract
from lerobot_lidea.distill.config import PairsConfig
from lerobot_lidea.distill.crops import DistillViews

NO_ROI_BOX = torch.zeros(4)


def open_pairs_dataset(pairs: PairsConfig) -> LeRobotDataset:
    """Opens the pair dataset (local folder first, so it works offline)."""
    if pairs.root is not None and not (Path(pairs.root) / "meta" / "info.json").is_file():
        raise FileNotFoundError(
            f"--pairs.root={pairs.root!r} is not a LeRobotDataset folder (no meta/info.json); write one with "
            "lidea-sim-pairs, lidea-convert or lidea-synthesize-pseudo"
        )
    return LeRobotDataset(pairs.repo_id, root=pairs.root, episodes=pairs.episodes)


def pair_image_keys(stage: int, image_key: str = "") -> tuple[str, str]:
    """(teacher-domain, student-domain) image keys of a stage; stage 0 reads ``image_key`` for both."""
    if stage == 0:
        return image_key, image_key
    if stage == 1:
        return contract.PAIR_HUMAN_KEY, contract.PAIR_PSEUDO_ROBOT_KEY
    return contract.PAIR_PSEUDO_ROBOT_KEY, contract.PAIR_ROBOT_KEY


def check_pair_keys(dataset: LeRobotDataset, image_keys: tuple[str, str], stage: int) -> None:
    """Raises if ``dataset`` lacks ``image_keys`` or (stages 1 and 2) the RoI box."""
    if stage == 0:
        if image_keys[0] not in dataset.meta.features:
            image_features = sorted(
                key for key in dataset.meta.features if key.startswith("observation.images.")
            )
            raise ValueError(
                f"--pairs.image_key={image_keys[0]} is not a feature of {dataset.root}; its images: "
                f"{image_features}"
            )
        return
    missing = [key for key in (*image_keys, contract.ROI_BOX_KEY) if key not in dataset.meta.features]
    if missing:
        raise ValueError(
            f"pair dataset {dataset.root} lacks {missing}; it has {sorted(dataset.meta.features)}. "
            f"Stage 1 needs {contract.PAIR_HUMAN_KEY} + {contract.PAIR_PSEUDO_ROBOT_KEY}, stage 2 needs "
            f"{contract.PAIR_PSEUDO_ROBOT_KEY} + {contract.PAIR_ROBOT_KEY}, both {contract.ROI_BOX_KEY}"
        )


def mixed_seed(*values: int) -> int:
    """A well-mixed 32-bit seed from non-negative integers (e.g. ``(seed, epoch, index)`` of one sample)."""
    return int(np.random.SeedSequence(list(values)).generate_state(1)[0])


class PairViewsDataset(Dataset):
    """Pairs of one stage, turned into teacher/student views by :class:`DistillViews`."""

    def __init__(
        self, dataset: LeRobotDataset, teacher_key: str, student_key: str, views: DistillViews, seed: int
    ):
        self.dataset = dataset
        self.teacher_key = teacher_key
        self.student_key = student_key
        self.views = views
        self.seed = seed

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, item: tuple[int, int]) -> dict[str, torch.Tensor]:
        epoch, index = item
        frame = self.dataset[index]
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(mixed_seed(self.seed, epoch, index))
            roi_xyxy = frame.get(contract.ROI_BOX_KEY, NO_ROI_BOX)  # stage-0 data has none
            return self.views(frame[self.teacher_key], frame[self.student_key], roi_xyxy)


class EpochSampler(Sampler[tuple[int, int]]):
    """Yields ``(epoch, index)`` in a permutation seeded by ``(seed, epoch)``; :meth:`set_epoch` per epoch."""

    def __init__(self, num_samples: int, seed: int):
        self.num_samples = num_samples
        self.seed = seed
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __len__(self) -> int:
        return self.num_samples

    def __iter__(self) -> Iterator[tuple[int, int]]:
        generator = torch.Generator().manual_seed(mixed_seed(self.seed, self.epoch))
        for index in torch.randperm(self.num_samples, generator=generator).tolist():
            yield self.epoch, index
