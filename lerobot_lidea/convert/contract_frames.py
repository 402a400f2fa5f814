"""Records -> frames with exactly the data contract's features (``lerobot_lidea.dataset.contract``).

Human frames get the virtual gripper of :func:`lerobot_lidea.geometry.fit_gripper_to_hand` as their state, and
the next kept frame's state as their action (the last frame repeats its own state). Robot frames keep their
recorded state and action.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

import numpy as np

from lerobot_lidea.convert.config import MaskFallback
from lerobot_lidea.convert.errors import BadInputError
from lerobot_lidea.convert.masks import hand_mask_from_keypoints
from lerobot_lidea.convert.record import FrameRecord, PairRecord
from lerobot_lidea.dataset import contract
from lerobot_lidea.geometry.hand_fit import fit_gripper_to_hand
from lerobot_lidea.geometry.rotations import pose_to_tcp_vector


def human_state(record: FrameRecord) -> np.ndarray:
    """(10,) virtual-gripper TCP vector fitted to the frame's hand keypoints (base frame)."""
    try:
        T_base_tcp, opening = fit_gripper_to_hand(record.keypoints_base)
    except ValueError as error:
        raise BadInputError(record.source_of("keypoints_base"), "hand keypoints", str(error)) from None
    return pose_to_tcp_vector(T_base_tcp, opening).astype(np.float32)


def with_next_state_actions(
    states: Iterable[tuple[FrameRecord, np.ndarray]],
) -> Iterator[tuple[FrameRecord, np.ndarray, np.ndarray]]:
    """(record, state) pairs -> (record, state, action = next state; the last frame's action = its state)."""
    previous = None
    for record, state in states:
        if previous is not None:
            yield previous[0], previous[1], state
        previous = (record, state)
    if previous is not None:
        yield previous[0], previous[1], previous[1]


class _EpisodeBreak:
    """Marker between two continuous parts of an episode (frames were skipped in between)."""

    def __repr__(self) -> str:
        return "EPISODE_BREAK"


EPISODE_BREAK = _EpisodeBreak()


def continuous(previous: FrameRecord | PairRecord | None, record: FrameRecord | PairRecord) -> bool:
    """Whether ``record`` directly follows ``previous`` in the source (always, where frames have no
    ``frame_number``)."""
    before, after = getattr(previous, "frame_number", None), getattr(record, "frame_number", None)
    if before is None or after is None:
        return True
    return after == before + 1


def with_next_state_actions_split(
    states: Iterable[tuple[FrameRecord, np.ndarray]],
) -> Iterator[tuple[FrameRecord, np.ndarray, np.ndarray] | _EpisodeBreak]:
    """:func:`with_next_state_actions` that never reaches across skipped frames: where ``frame_number`` jumps,
    the frame before the gap repeats its own state as action and :data:`EPISODE_BREAK` is yielded."""
    previous = None
    for record, state in states:
        if previous is not None:
            if continuous(previous[0], record):
                yield previous[0], previous[1], state
            else:
                yield previous[0], previous[1], previous[1]
                yield EPISODE_BREAK
        previous = (record, state)
    if previous is not None:
        yield previous[0], previous[1], previous[1]


def depth_to_millimetres(depth_m: np.ndarray | None, height: int, width: int) -> np.ndarray:
    """(H, W, 1) uint16 millimetres, the contract's storage of depth (0 = no measurement)."""
    if depth_m is None:
        return np.zeros((height, width, 1), dtype=np.uint16)
    return contract.stored_depth(contract.depth_m_to_mm(depth_m))[..., None]


def demo_frame(
    record: FrameRecord,
    state: np.ndarray,
    action: np.ndarray,
    mask_fallback: MaskFallback = MaskFallback.KEYPOINTS,
    camera: str = contract.DEFAULT_CAMERA,
) -> dict[str, object]:
    """The contract frame of a human or robot record (without ``task``)."""
    height, width = record.image_size
    if record.is_robot:
        mask = np.zeros((height, width), dtype=bool)
        keypoints = np.zeros(3 * contract.NUM_HAND_KEYPOINTS, dtype=np.float32)
        joints = record.joints
        embodiment = contract.Embodiment.ROBOT
    else:
        mask = record.hand_mask
        if mask is None:
            mask = (
                hand_mask_from_keypoints(record.keypoints_cam(), record.K, height, width)
                if mask_fallback == MaskFallback.KEYPOINTS
                else np.zeros((height, width), dtype=bool)
            )
        keypoints = record.keypoints_base.reshape(-1)
        joints = np.zeros(contract.NUM_JOINTS)
        embodiment = contract.Embodiment.HUMAN
    return {
        contract.rgb_key(camera): record.rgb,
        contract.depth_key(camera): depth_to_millimetres(record.depth_m, height, width),
        contract.hand_mask_key(camera): contract.hand_mask_frame_value(mask),
        contract.intrinsics_key(camera): np.asarray(record.K, dtype=np.float32).reshape(9),
        contract.extrinsics_key(camera): np.asarray(record.T_base_cam, dtype=np.float32).reshape(16),
        contract.STATE_KEY: np.asarray(state, dtype=np.float32),
        contract.ACTION_KEY: np.asarray(action, dtype=np.float32),
        contract.JOINTS_KEY: np.asarray(joints, dtype=np.float32),
        contract.HAND_KEYPOINTS_KEY: np.asarray(keypoints, dtype=np.float32),
        contract.EMBODIMENT_KEY: np.array([float(embodiment)], dtype=np.float32),
    }


def pair_frame(record: PairRecord) -> dict[str, np.ndarray]:
    """The contract frame of a distillation pair (without ``task``)."""
    return {**record.images, contract.ROI_BOX_KEY: np.asarray(record.roi_box, dtype=np.float32)}
