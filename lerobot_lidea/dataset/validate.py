"""``lidea-validate-dataset``: check a local LeRobotDataset against the LIDEA data contract.

    lidea-validate-dataset --repo_id=local/my_demos --root=/data/my_demos [--check_images=false]

Demo datasets (robot or human) and distillation pair datasets are recognised from their features. Every
violation names the check, the key, the episode/frame and the expected vs found value; the exit code is 1 if
there is any. See docs/data-contract.md for the contract itself.
"""

import json
import logging
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
from lerobot.configs import parser
from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from tqdm import tqdm

from lerobot_lidea.dataset import contract
from lerobot_lidea.geometry.validation import check_intrinsics, check_rigid_transform
from lerobot_lidea.utils.cli import command
from lerobot_lidea.utils.flags import check_min

VISUAL_DTYPES = ("image", "video")
ROTATION_TOL = 1e-3  # float32 storage of rot6d / extrinsics


@dataclass
class ValidateDatasetConfig:
    repo_id: str
    root: str | None = None  # default: $HF_LEROBOT_HOME/<repo_id>
    camera: str = contract.DEFAULT_CAMERA
    check_images: bool = True  # decode depth and hand masks (slower)
    image_stride: int = 1  # with check_images: decode every n-th frame
    max_reported: int = 20  # violations printed per check

    def __post_init__(self) -> None:
        check_min(self.image_stride, "--image_stride", 1)
        check_min(self.max_reported, "--max_reported", 0)


@dataclass(frozen=True)
class Violation:
    check: str
    key: str
    episode: int | None
    frame: int | None
    expected: str
    found: str

    def __str__(self) -> str:
        where = "" if self.episode is None else f" episode {self.episode} frame {self.frame}"
        return f"[{self.check}] {self.key}{where}: expected {self.expected}, found {self.found}"


def _dataset_kind(features: dict) -> int | None:
    """Pair stage (1 or 2) of a pair dataset, None for a demo dataset."""
    if contract.PAIR_HUMAN_KEY in features:
        return 1
    if contract.PAIR_ROBOT_KEY in features:
        return 2
    return None


def _expected_features(features: dict, camera: str, stage: int | None) -> dict[str, dict]:
    """Contract features at the dataset's own image size (taken from its colour image feature) and, for a
    demo dataset, with its own arm's joint names (those of its ``observation.joints``, the default arm's if
    it names none)."""
    image_key = contract.rgb_key(camera) if stage is None else contract.PAIR_PSEUDO_ROBOT_KEY
    height, width = tuple(features.get(image_key, {}).get("shape", (480, 640)))[:2]
    if stage is None:
        names = features.get(contract.JOINTS_KEY, {}).get("names")
        named = isinstance(names, list) and names and len(set(map(str, names))) == len(names)
        joint_names = [str(name) for name in names] if named else contract.JOINT_NAMES
        return contract.demo_features(height, width, camera, joint_names=joint_names)
    return contract.pair_features(stage, height, width)


def check_features(features: dict, expected: dict[str, dict]) -> list[Violation]:
    """Presence, dtype, shape and depth info of every contract feature, names of the joint feature."""
    violations = []
    for key, spec in expected.items():
        if key not in features:
            violations.append(
                Violation("feature present", key, None, None, f"a {spec['dtype']} feature", "missing")
            )
            continue
        found = features[key]
        expected_dtypes = VISUAL_DTYPES if spec["dtype"] in VISUAL_DTYPES else (spec["dtype"],)
        if key.endswith("_hand_mask"):
            expected_dtypes = ("image",)  # lossless PNG, never video
        if found["dtype"] not in expected_dtypes:
            violations.append(
                Violation("feature dtype", key, None, None, " or ".join(expected_dtypes), found["dtype"])
            )
        if tuple(found["shape"]) != tuple(spec["shape"]):
            violations.append(
                Violation(
                    "feature shape", key, None, None, str(tuple(spec["shape"])), str(tuple(found["shape"]))
                )
            )
        if key == contract.JOINTS_KEY and found.get("names") != spec["names"]:
            violations.append(
                Violation("feature names", key, None, None, "distinct joint names", str(found.get("names")))
            )
        if spec.get("info", {}).get("is_depth_map") and not (found.get("info") or {}).get("is_depth_map"):
            violations.append(
                Violation("depth info", key, None, None, "info.is_depth_map = true", str(found.get("info")))
            )
    return violations


class _FrameChecker:
    """Collects per-frame violations; ``rows`` index the numeric columns of the whole dataset."""

    def __init__(self, episodes: np.ndarray, frames: np.ndarray):
        self.episodes, self.frames = episodes, frames
        self.violations: list[Violation] = []

    def flag(self, check: str, key: str, row: int, expected: str, found: str) -> None:
        self.violations.append(
            Violation(check, key, int(self.episodes[row]), int(self.frames[row]), expected, found)
        )

    def finite(self, key: str, values: np.ndarray) -> None:
        for row in np.flatnonzero(~np.isfinite(values).all(axis=1)):
            self.flag("finite", key, row, "finite values", str(values[row].tolist()))

    def per_row(self, check: str, key: str, values: np.ndarray, validate) -> None:
        for row in range(len(values)):
            if np.isfinite(values[row]).all():
                try:
                    validate(values[row])
                except ValueError as error:
                    self.flag(check, key, row, "valid", str(error))

    def tcp_vectors(self, key: str, values: np.ndarray) -> None:
        r1, r2, width = values[:, 3:6], values[:, 6:9], values[:, 9]
        error = np.stack(
            [
                np.abs(np.linalg.norm(r1, axis=1) - 1),
                np.abs(np.linalg.norm(r2, axis=1) - 1),
                np.abs((r1 * r2).sum(1)),
            ],
            axis=1,
        ).max(axis=1)
        for row in np.flatnonzero(error > ROTATION_TOL):
            self.flag(
                "rot6d orthonormal",
                key,
                row,
                f"two orthonormal rows (tol {ROTATION_TOL})",
                f"max deviation {error[row]:.3g}",
            )
        for row in np.flatnonzero((width < 0) | (width > contract.GRIPPER_STROKE_M + 1e-6)):
            self.flag(
                "width within stroke",
                key,
                row,
                f"width in [0, {contract.GRIPPER_STROKE_M}] m",
                f"{width[row]:.4f}",
            )


def _column(table: dict, key: str, width: int) -> np.ndarray:
    return np.asarray(table[key], dtype=np.float64).reshape(len(table[key]), width)


def check_numeric_frames(dataset: LeRobotDataset, camera: str, stage: int | None) -> list[Violation]:
    """Vectorised checks of the non-image columns of every frame."""
    features = dataset.meta.features
    if stage is None:
        keys = [
            contract.intrinsics_key(camera),
            contract.extrinsics_key(camera),
            contract.STATE_KEY,
            contract.ACTION_KEY,
            contract.JOINTS_KEY,
            contract.HAND_KEYPOINTS_KEY,
            contract.EMBODIMENT_KEY,
        ]
    else:
        keys = [contract.ROI_BOX_KEY]
    keys = [k for k in keys if k in features]
    table = dataset.hf_dataset.with_format("numpy").select_columns([*keys, "episode_index", "frame_index"])[:]
    checker = _FrameChecker(table["episode_index"], table["frame_index"])
    columns = {k: _column(table, k, int(np.prod(features[k]["shape"]))) for k in keys}
    for key, values in columns.items():
        checker.finite(key, values)

    if stage is not None:
        _check_roi_boxes(
            checker, columns.get(contract.ROI_BOX_KEY), features[contract.PAIR_PSEUDO_ROBOT_KEY]["shape"]
        )
        return checker.violations

    if (K := columns.get(contract.intrinsics_key(camera))) is not None:
        checker.per_row("valid K", contract.intrinsics_key(camera), K, lambda k: check_intrinsics(k, "K"))
    if (T := columns.get(contract.extrinsics_key(camera))) is not None:
        checker.per_row(
            "rigid extrinsics",
            contract.extrinsics_key(camera),
            T,
            lambda t: check_rigid_transform(t, "T_base_cam", atol=ROTATION_TOL),
        )
    for key in (contract.STATE_KEY, contract.ACTION_KEY):
        if key in columns:
            checker.tcp_vectors(key, columns[key])
    embodiment = columns.get(contract.EMBODIMENT_KEY)
    if embodiment is not None:
        tags = [int(e) for e in contract.Embodiment]
        for row in np.flatnonzero(~np.isin(embodiment[:, 0], tags)):
            checker.flag(
                "embodiment tag", contract.EMBODIMENT_KEY, row, f"one of {tags}", str(embodiment[row, 0])
            )
        keypoints = columns.get(contract.HAND_KEYPOINTS_KEY)
        if keypoints is not None:
            human = embodiment[:, 0] == contract.Embodiment.HUMAN
            for row in np.flatnonzero(human & ~np.any(keypoints != 0, axis=1)):
                checker.flag(
                    "human keypoints",
                    contract.HAND_KEYPOINTS_KEY,
                    row,
                    "non-zero keypoints on a human frame",
                    "all zeros",
                )
    return checker.violations


def _check_roi_boxes(checker: _FrameChecker, boxes: np.ndarray | None, image_shape: tuple[int, ...]) -> None:
    if boxes is None:
        return
    height, width = image_shape[:2]
    x0, y0, x1, y1 = boxes.T
    bad = ~((x0 >= 0) & (x0 < x1) & (x1 <= width) & (y0 >= 0) & (y0 < y1) & (y1 <= height))
    for row in np.flatnonzero(bad & np.isfinite(boxes).all(axis=1)):
        checker.flag(
            "roi_box inside image",
            contract.ROI_BOX_KEY,
            row,
            f"0 <= x_min < x_max <= {width}, 0 <= y_min < y_max <= {height}",
            str(boxes[row].tolist()),
        )


def check_image_frames(dataset: LeRobotDataset, camera: str, stride: int) -> list[Violation]:
    """Decode depth and hand masks: depth finite and >= 0, masks binary and empty on robot frames."""
    depth_key, mask_key = contract.depth_key(camera), contract.hand_mask_key(camera)
    violations = []
    for index in tqdm(range(0, len(dataset), stride), desc="images", leave=False):
        try:
            item = dataset[index]
        except Exception as error:  # a corrupt image or video file: report it, check the other frames
            row = dataset.hf_dataset.select_columns(["episode_index", "frame_index"])[index]
            episode, frame = int(row["episode_index"]), int(row["frame_index"])
            found = f"{type(error).__name__}: {error}"
            violations.append(
                Violation("frame decodable", "images", episode, frame, "decodable images", found)
            )
            continue
        episode, frame = int(item["episode_index"]), int(item["frame_index"])
        if depth_key in item:
            depth = item[depth_key].numpy()
            if not np.isfinite(depth).all() or (depth < 0).any():
                violations.append(
                    Violation(
                        "depth finite and >= 0",
                        depth_key,
                        episode,
                        frame,
                        "finite depth >= 0 (0 = hole)",
                        f"min {np.nanmin(depth):.4g}, {int((~np.isfinite(depth)).sum())} non-finite",
                    )
                )
        if mask_key in item:
            mask = item[mask_key].numpy()
            values = np.unique(mask)
            if not np.isin(values, (0.0, 1.0)).all():
                violations.append(
                    Violation(
                        "mask binary",
                        mask_key,
                        episode,
                        frame,
                        "values in {0, 255}",
                        f"{len(values)} distinct values, e.g. {np.round(values[:4] * 255).tolist()}",
                    )
                )
            embodiment = item.get(contract.EMBODIMENT_KEY)
            if embodiment is not None and int(embodiment) == contract.Embodiment.ROBOT and (mask > 0).any():
                violations.append(
                    Violation(
                        "robot mask empty",
                        mask_key,
                        episode,
                        frame,
                        "an all-zero mask on a robot frame",
                        f"{int((mask > 0).sum())} hand pixels",
                    )
                )
    return violations


def _unreadable_parquet_files(root: Path, folder: Path) -> list[Violation]:
    """One violation per parquet file under ``folder`` whose footer pyarrow cannot read."""
    violations = []
    for path in sorted(folder.rglob("*.parquet")):
        try:
            pq.read_metadata(path)
        except Exception as error:
            found = f"{type(error).__name__}: {error}"
            name = str(path.relative_to(root))
            violations.append(Violation("file readable", name, None, None, "a readable parquet file", found))
    return violations


def unreadable_data_files(root: Path) -> list[Violation]:
    """One violation per parquet file under ``root/data`` whose footer pyarrow cannot read."""
    return _unreadable_parquet_files(Path(root), Path(root) / "data")


def unreadable_metadata_files(root: Path) -> list[Violation]:
    """One violation per file under ``root/meta`` that does not parse (``*.json``, ``**/*.parquet``)."""
    meta, violations = Path(root) / "meta", []
    for path in sorted(meta.glob("*.json")):
        try:
            json.loads(path.read_text())
        except (OSError, ValueError) as error:
            found = f"{type(error).__name__}: {error}"
            name = str(path.relative_to(root))
            violations.append(Violation("file readable", name, None, None, "a readable JSON file", found))
    return violations + _unreadable_parquet_files(Path(root), meta)


def validate_dataset(
    repo_id: str,
    root: str | Path | None = None,
    camera: str = contract.DEFAULT_CAMERA,
    check_images: bool = True,
    image_stride: int = 1,
) -> list[Violation]:
    """All contract violations of a local dataset (empty list = valid).

    An unreadable or corrupt metadata file is a violation naming the file (the other checks are skipped); a
    ``root`` that does not exist or has no ``meta/info.json`` raises FileNotFoundError (a usage error)."""
    if root is not None and not (Path(root) / "meta" / "info.json").is_file():
        problem = (
            "no such directory" if not Path(root).exists() else "not a LeRobotDataset (no meta/info.json)"
        )
        raise FileNotFoundError(f"--root={root}: {problem}")
    if root is not None and (unreadable := unreadable_metadata_files(Path(root))):
        return unreadable  # every other check needs the metadata
    try:
        meta = LeRobotDatasetMetadata(repo_id, root=root)
    except Exception as error:
        if root is None:  # no local dataset: the Hub fallback raises various errors offline
            raise FileNotFoundError(f"cannot load dataset {repo_id!r}: {error}") from error
        found = f"{type(error).__name__}: {error}"
        return [Violation("metadata loadable", "meta", None, None, "loadable dataset metadata", found)]
    stage = _dataset_kind(meta.features)
    violations = check_features(meta.features, _expected_features(meta.features, camera, stage))
    unreadable = unreadable_data_files(meta.root)
    if unreadable:  # the frame checks need every data file
        return violations + unreadable
    try:
        dataset = LeRobotDataset(repo_id, root=root)
    except Exception as error:
        found = f"{type(error).__name__}: {error}"
        return [*violations, Violation("dataset loadable", "data", None, None, "a loadable dataset", found)]
    violations += check_numeric_frames(dataset, camera, stage)
    if check_images and stage is None:
        violations += check_image_frames(dataset, camera, image_stride)
    return violations


def summarise(violations: list[Violation], max_reported: int) -> str:
    if not violations:
        return "OK: the dataset satisfies the LIDEA data contract."
    lines = [f"{len(violations)} contract violation(s):"]
    counts = Counter(v.check for v in violations)
    for check, count in counts.items():
        lines.append(f"  {check}: {count}")
        lines += [f"    {v}" for v in [v for v in violations if v.check == check][:max_reported]]
        if count > max_reported:
            lines.append(f"    ... {count - max_reported} more")
    return "\n".join(lines)


@command("lidea-validate-dataset")
@parser.wrap()
def main(cfg: ValidateDatasetConfig) -> None:
    logging.basicConfig(level=logging.INFO)
    violations = validate_dataset(cfg.repo_id, cfg.root, cfg.camera, cfg.check_images, cfg.image_stride)
    print(summarise(violations, cfg.max_reported))
    sys.exit(1 if violations else 0)


if __name__ == "__main__":
    main()
