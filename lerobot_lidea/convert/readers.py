"""File readers that turn every I/O or format problem into a :class:`BadInputError` naming the file."""

from __future__ import annotations

import json
import pickle
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import av
import cv2
import numpy as np
import torch
import yaml

from lerobot_lidea.convert.errors import BadInputError, Scope


def require_file(path: Path, field: str, scope: Scope = Scope.FRAME) -> Path:
    if not path.is_file():
        raise BadInputError(path, field, "file is missing", scope)
    return path


def read_rgb(path: Path, field: str = "rgb") -> np.ndarray:
    """(H, W, 3) uint8 RGB from any image format OpenCV reads."""
    require_file(path, field)
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise BadInputError(path, field, "not a readable image")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def read_depth_png(path: Path, units_per_metre: float, field: str = "depth") -> np.ndarray:
    """(H, W) float32 metres from a uint16 depth PNG storing ``units_per_metre`` units per metre."""
    require_file(path, field)
    raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if raw is None:
        raise BadInputError(path, field, "not a readable image")
    if raw.dtype != np.uint16 or raw.ndim != 2:
        raise BadInputError(path, field, f"expected a single-channel uint16 PNG, got {raw.dtype} {raw.shape}")
    return raw.astype(np.float32) / np.float32(units_per_metre)


def load_json(path: Path, field: str, scope: Scope = Scope.EPISODE) -> Any:
    require_file(path, field, scope)
    try:
        return json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as error:
        raise BadInputError(path, field, f"unreadable JSON ({error})", scope) from None


def load_yaml(path: Path, field: str, scope: Scope = Scope.EPISODE) -> Any:
    require_file(path, field, scope)
    try:
        return yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as error:
        raise BadInputError(path, field, f"unreadable YAML ({error})", scope) from None


def load_pickle(path: Path, field: str, scope: Scope = Scope.EPISODE) -> Any:
    """Unpickle a dataset annotation file (they may hold torch tensors, hence the torch import above)."""
    require_file(path, field, scope)
    try:
        with path.open("rb") as f:
            return pickle.load(f)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ModuleNotFoundError) as error:
        raise BadInputError(path, field, f"unreadable pickle ({error})", scope) from None


def load_npz(path: Path, field: str, scope: Scope = Scope.FRAME) -> dict[str, np.ndarray]:
    require_file(path, field, scope)
    try:
        with np.load(path, allow_pickle=False) as data:
            return {key: data[key] for key in data.files}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as error:  # BadZipFile: a truncated file
        raise BadInputError(path, field, f"unreadable .npz ({error})", scope) from None


def load_npy(path: Path, field: str, scope: Scope = Scope.EPISODE) -> np.ndarray:
    require_file(path, field, scope)
    try:
        return np.load(path, allow_pickle=False)
    except (OSError, ValueError) as error:
        raise BadInputError(path, field, f"unreadable .npy ({error})", scope) from None


def to_numpy(value: Any, path: Path, field: str, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """A float64 array from a NumPy array, torch tensor or list; checks the shape and finiteness."""
    if isinstance(value, torch.Tensor):
        value = value.detach().cpu().numpy()
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise BadInputError(path, field, f"expected numbers, got {type(value).__name__}") from None
    if shape is not None:
        if array.size != int(np.prod(shape)):
            raise BadInputError(path, field, f"expected shape {shape}, got {array.shape}")
        array = array.reshape(shape)
    if not np.isfinite(array).all():
        raise BadInputError(path, field, "contains NaN or inf")
    return array


def iter_video_frames(path: Path, field: str, pixel_format: str = "rgb24") -> Iterator[np.ndarray]:
    """Decode every frame of a video file (``rgb24`` -> (H, W, 3) uint8, ``gray16le`` -> (H, W) uint16)."""
    require_file(path, field, Scope.EPISODE)
    try:
        with av.open(str(path)) as container:
            for frame in container.decode(video=0):
                yield frame.to_ndarray(format=pixel_format)
    except av.FFmpegError as error:
        raise BadInputError(path, field, f"undecodable video ({error})", Scope.EPISODE) from None
