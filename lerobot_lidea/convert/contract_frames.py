"""Records -> contract frames (built by :mod:`lerobot_lidea.dataset.frames`).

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
from lerobot_lidea.dataset.frames import demo_frame, pair_frame
from lerobot_lidea.geometry.hand_fit import fit_gripper_to_hand
from lerobot_lidea.geometry.rotations import pose_to_tcp_vector


def human_state(record: FrameRecord) -> np.ndarray:
    """(10,) virtual-gripper TCP vector fitted to the frame's hand keypoints (base frame)."""
    try:
        T_base_tcp, width = fit_gripper_to_hand(record.keypoints_base)
    except ValueError as error:
        raise BadInputError(record.source_of("keypoints_base"), "hand keypoints", str(error)) from None
    return pose_to_tcp_vector(T_base_tcp, width).astype(np.float32)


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


def record_demo_frame(
    record: FrameRecord,
    state: np.ndarray,
    action: np.ndarray,
    mask_fallback: MaskFallback = MaskFallback.KEYPOINTS,
    camera: str = contract.DEFAULT_CAMERA,
    num_joints: int = contract.NUM_JOINTS,
) -> dict[str, object]:
    """The contract frame of a human or robot record (without ``task``); a human frame's
    ``observation.joints`` is ``num_joints`` zeros (the dataset's arm)."""
    depth_mm = None if record.depth_m is None else contract.depth_m_to_mm(record.depth_m)
    if record.is_robot:
        embodiment_fields = {"embodiment": contract.Embodiment.ROBOT, "joints": record.joints}
    else:
        mask = record.hand_mask
        if mask is None and mask_fallback == MaskFallback.KEYPOINTS:
            height, width = record.image_size
            mask = hand_mask_from_keypoints(record.keypoints_cam(), record.K, height, width)
        embodiment_fields = {
            "embodiment": contract.Embodiment.HUMAN,
            "hand_mask": mask,
            "hand_keypoints_base": record.keypoints_base,
            "joints": np.zeros(num_joints),
        }
    return demo_frame(
        rgb=record.rgb,
        depth_mm=depth_mm,
        K=record.K,
        T_base_cam=record.T_base_cam,
        state=state,
        action=action,
        camera=camera,
        **embodiment_fields,
    )


def record_pair_frame(record: PairRecord) -> dict[str, np.ndarray]:
    """The contract frame of a distillation pair (without ``task``)."""
    return pair_frame(record.images, record.roi_box)
