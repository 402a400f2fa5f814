"""Fit the virtual gripper (TCP pose + width) to 21 hand keypoints (OpenPose order, metres).

Orientation from the hand: approach a = from the knuckles (mean of the index/middle MCPs 5 and 9, or the
wrist 0) to the tip midpoint; closing axis y = the thumb tip (4) -> index tip (8) line wherever the tips are
at least ``TIP_LINE_FULL_M`` apart, so that both pads land on the fingertips even when the knuckles are
offset along the pinch (as on real hands); below ``TIP_LINE_NONE_M`` the short, noisy tip line only sets y
after orthogonalising it against a (the knuckles' ~9 cm baseline goes first), and in between y blends the
two linearly in the tip distance. z = a made orthogonal to y; x = y x z. On a hand whose knuckles are
symmetric about the pinch both give the same frame.

Width = clamp(|p8 - p4| - tip_bias, 0, stroke): with the default bias of one pad thickness, the template's
pad centres land exactly on the two fingertips. Position: the translation minimising the squared distances of
the left/right pad centres to the index/thumb tips, which for the symmetric pads is the tip midpoint (also
when the width is clamped).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from lerobot_lidea.dataset.contract import GRIPPER_STROKE_M, NUM_HAND_KEYPOINTS, HandKeypoint
from lerobot_lidea.geometry.gripper_template import PAD_SIZE
from lerobot_lidea.geometry.validation import check_finite_number

WRIST, THUMB_TIP, INDEX_TIP = HandKeypoint.WRIST, HandKeypoint.THUMB_TIP, HandKeypoint.INDEX_TIP
INDEX_MCP, MIDDLE_MCP = HandKeypoint.INDEX_MCP, HandKeypoint.MIDDLE_MCP
DEFAULT_TIP_BIAS_M = PAD_SIZE[1]
TIP_LINE_NONE_M, TIP_LINE_FULL_M = 0.03, 0.06  # tip distances where y starts / ends following the tip line
_MIN_AXIS_NORM = 1e-6


def _unit(v: np.ndarray, what: str) -> np.ndarray:
    norm = np.linalg.norm(v)
    if norm < _MIN_AXIS_NORM:
        raise ValueError(f"cannot fit the gripper: {what} is degenerate (length {norm:.2e} m)")
    return v / norm


def _check_keypoints(keypoints: np.ndarray, sequence: bool = False) -> np.ndarray:
    """(21, 3) / (63,) -> (21, 3), or with ``sequence`` (T, 21, 3) / (T, 63) -> (T, 21, 3); float64."""
    keypoints = np.asarray(keypoints, dtype=np.float64)
    batch_ndim = int(sequence)
    if keypoints.ndim == batch_ndim + 1 and keypoints.shape[-1] == 3 * NUM_HAND_KEYPOINTS:
        keypoints = keypoints.reshape(*keypoints.shape[:-1], NUM_HAND_KEYPOINTS, 3)
    if keypoints.ndim != batch_ndim + 2 or keypoints.shape[-2:] != (NUM_HAND_KEYPOINTS, 3):
        expected = "(T, 21, 3)" if sequence else "(21, 3)"
        raise ValueError(
            f"keypoints must have shape {expected} (OpenPose order, metres), got {keypoints.shape}"
        )
    return keypoints


def fit_gripper_to_hand(
    keypoints: np.ndarray,
    tip_bias: float = DEFAULT_TIP_BIAS_M,
    approach_from: Literal["mcp", "wrist"] = "mcp",
) -> tuple[np.ndarray, float]:
    """(21, 3) keypoints (or (63,)) in a frame F -> (T_F_tcp (4, 4) float64, gripper width m).

    Raises ValueError on NaN/inf keypoints, a degenerate hand (coincident tips, approach along the tips) or a
    ``tip_bias`` that is not a finite width >= 0 (metres).
    """
    tip_bias = check_finite_number(tip_bias, "tip_bias", minimum=0.0)
    keypoints = _check_keypoints(keypoints)
    if not np.isfinite(keypoints).all():
        raise ValueError("keypoints contain NaN/inf: cannot fit the gripper to a missing hand")
    thumb, index = keypoints[THUMB_TIP], keypoints[INDEX_TIP]
    tip_center = (thumb + index) / 2
    if approach_from == "mcp":
        knuckles = (keypoints[INDEX_MCP] + keypoints[MIDDLE_MCP]) / 2
    elif approach_from == "wrist":
        knuckles = keypoints[WRIST]
    else:
        raise ValueError(f"approach_from must be 'mcp' or 'wrist', got {approach_from!r}")
    approach = _unit(tip_center - knuckles, "the knuckles -> fingertips approach")
    tip_line = _unit(index - thumb, "the thumb-tip -> index-tip axis")
    closing = _unit(
        tip_line - tip_line.dot(approach) * approach, "the closing axis orthogonal to the approach"
    )
    tip_distance = float(np.linalg.norm(index - thumb))
    weight = np.clip((tip_distance - TIP_LINE_NONE_M) / (TIP_LINE_FULL_M - TIP_LINE_NONE_M), 0.0, 1.0)
    y_axis = _unit(weight * tip_line + (1.0 - weight) * closing, "the closing axis")
    z_axis = _unit(approach - approach.dot(y_axis) * y_axis, "the approach orthogonal to the closing axis")
    T = np.eye(4)
    T[:3, :3] = np.stack([np.cross(y_axis, z_axis), y_axis, z_axis], axis=1)
    T[:3, 3] = tip_center
    width = float(np.clip(tip_distance - tip_bias, 0.0, GRIPPER_STROKE_M))
    return T, width


def _gaussian_rotation_smoothing(rotations: Rotation, sigma: float) -> Rotation:
    """Gaussian-weighted chordal SO(3) mean over a +-3 sigma window at every frame."""
    radius = max(1, int(round(3 * sigma)))
    offsets = np.arange(-radius, radius + 1)
    weights = np.exp(-0.5 * (offsets / sigma) ** 2)
    n = len(rotations)
    smoothed = []
    for t in range(n):
        window = np.clip(t + offsets, 0, n - 1)
        smoothed.append(rotations[window].mean(weights=weights))
    return Rotation.concatenate(smoothed)


def fit_gripper_to_hand_sequence(
    keypoints: np.ndarray,
    smoothing: float = 1.0,
    tip_bias: float = DEFAULT_TIP_BIAS_M,
    approach_from: Literal["mcp", "wrist"] = "mcp",
) -> tuple[np.ndarray, np.ndarray]:
    """(T, 21, 3) keypoints -> ((T, 4, 4) TCP poses, (T,) widths), temporally smoothed.

    A frame with any NaN keypoint is missing: it takes the fit of the previous observed frame (carry-forward;
    leading missing frames take the first observed one). With ``smoothing`` = sigma > 0 (frames), positions
    and widths are Gaussian-filtered and rotations replaced by Gaussian-weighted SO(3) means (edges: nearest
    frame repeated). Raises ValueError if every frame is missing.
    """
    keypoints = _check_keypoints(keypoints, sequence=True)
    if isinstance(smoothing, bool) or not isinstance(smoothing, int | float | np.integer | np.floating):
        raise ValueError(f"smoothing must be a number >= 0 (Gaussian sigma in frames), got {smoothing!r}")
    if not (np.isfinite(smoothing) and smoothing >= 0):
        raise ValueError(f"smoothing must be finite and >= 0 (Gaussian sigma in frames), got {smoothing!r}")
    tip_bias = check_finite_number(tip_bias, "tip_bias", minimum=0.0)
    observed = np.isfinite(keypoints).all(axis=(1, 2))
    if not observed.any():
        raise ValueError(f"keypoints: all {len(keypoints)} frames are missing (NaN), nothing to fit")
    fits = {t: fit_gripper_to_hand(keypoints[t], tip_bias, approach_from) for t in np.flatnonzero(observed)}
    source = np.maximum.accumulate(np.where(observed, np.arange(len(keypoints)), -1))
    source[source < 0] = np.flatnonzero(observed)[0]
    poses = np.stack([fits[t][0] for t in source])
    widths = np.array([fits[t][1] for t in source])
    if smoothing > 0 and len(keypoints) > 1:
        poses[:, :3, 3] = gaussian_filter1d(poses[:, :3, 3], smoothing, axis=0, mode="nearest")
        widths = np.clip(gaussian_filter1d(widths, smoothing, mode="nearest"), 0.0, GRIPPER_STROKE_M)
        poses[:, :3, :3] = _gaussian_rotation_smoothing(
            Rotation.from_matrix(poses[:, :3, :3]), smoothing
        ).as_matrix()
    return poses, widths
