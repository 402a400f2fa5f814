"""GripperTemplate geometry (stroke, pads, consistency with the URDF) and the hand -> gripper fit."""

import numpy as np
import pytest
import yourdfpy
from scipy.spatial.transform import Rotation

from lerobot_lidea.geometry.gripper_template import GripperTemplate
from lerobot_lidea.geometry.hand_fit import fit_gripper_to_hand, fit_gripper_to_hand_sequence

GRIPPER_LINKS = ("gripper_base", "left_finger", "right_finger")


def _urdf_boxes_in_tcp(urdf_path: str, width: float) -> list[tuple[np.ndarray, np.ndarray]]:
    """(T_tcp_box, half extents) of every gripper collision box of the URDF at this width."""
    urdf = yourdfpy.URDF.load(urdf_path, load_meshes=False, load_collision_meshes=False)
    urdf.update_cfg({"finger_joint": width / 2})
    boxes = []
    for link in GRIPPER_LINKS:
        T_tcp_link = urdf.get_transform(frame_to=link, frame_from="tcp")  # pose of link in tcp
        for collision in urdf.link_map[link].collisions:
            boxes.append((T_tcp_link @ collision.origin, np.asarray(collision.geometry.box.size) / 2))
    return boxes


@pytest.mark.parametrize("width", [0.0, 0.03, 0.085])
def test_template_lies_on_the_urdf_gripper_boxes(rizon_urdf_path, width):
    points = GripperTemplate(spacing=0.004).points(width).astype(np.float64)
    boxes = _urdf_boxes_in_tcp(rizon_urdf_path, width)
    on_some_surface = np.zeros(len(points), dtype=bool)
    covered = []
    for T_tcp_box, half in boxes:
        local = (points - T_tcp_box[:3, 3]) @ T_tcp_box[:3, :3]
        inside = (np.abs(local) <= half + 1e-6).all(1)
        on_face = inside & (np.abs(np.abs(local) - half) < 1e-6).any(1)
        on_some_surface |= on_face
        covered.append(on_face.sum())
    assert on_some_surface.all()
    assert min(covered) > 20  # every box is sampled
    signs = np.array(list(np.ndindex(2, 2, 2))) * 2 - 1
    corners = np.concatenate([(signs * half) @ T[:3, :3].T + T[:3, 3] for T, half in boxes])
    np.testing.assert_allclose(points.min(0), corners.min(0), atol=1e-6)
    np.testing.assert_allclose(points.max(0), corners.max(0), atol=1e-6)


@pytest.mark.parametrize("width", [0.0, 0.02, 0.085])
def test_pad_inner_faces_follow_the_stroke(width):
    template = GripperTemplate(spacing=0.003)
    points = template.points(width)
    pads = np.abs(points[:, 2]) <= 0.0375 / 2 + 1e-6  # pad height band around the TCP
    np.testing.assert_allclose(np.abs(points[pads, 1]).min(), width / 2, atol=1e-6)
    np.testing.assert_allclose(np.abs(points[pads, 1]).max(), width / 2 + 0.008, atol=1e-6)
    assert points.dtype == np.float32 and len(points) == len(template)
    np.testing.assert_allclose(template.pad_centers(width)[:, 1], [width / 2 + 0.004, -width / 2 - 0.004])


def test_template_is_deterministic_and_spacing_controls_density():
    np.testing.assert_array_equal(GripperTemplate().points(0.04), GripperTemplate().points(0.04))
    assert len(GripperTemplate(spacing=0.0025)) > 3 * len(GripperTemplate(spacing=0.005))


@pytest.mark.parametrize("width", [-0.001, 0.0851, float("nan")])
def test_width_outside_the_stroke_is_an_error(width):
    with pytest.raises(ValueError, match=r"gripper width must be in \[0, 0.085\] m"):
        GripperTemplate().points(width)


def _synthetic_hand(T_tcp: np.ndarray, width: float, rng: np.random.Generator, noise: float) -> np.ndarray:
    """21 keypoints of a hand holding the gripper pose: fingertips on the pad centres, knuckles behind."""
    local = rng.normal(0.0, 0.02, (21, 3)) + [0.0, 0.0, -0.09]  # other joints: around the palm
    local[8] = [0.0, width / 2 + 0.004, 0.0]  # index tip on the left pad centre
    local[4] = [0.0, -width / 2 - 0.004, 0.0]  # thumb tip on the right pad centre
    local[5] = [0.02, 0.03, -0.08]  # index MCP
    local[9] = [-0.02, -0.03, -0.08]  # middle MCP (mean of the two is on the -z axis)
    local[0] = [0.0, -0.01, -0.16]  # wrist
    world = local @ T_tcp[:3, :3].T + T_tcp[:3, 3]
    return world + rng.normal(0.0, noise, world.shape)


def _random_pose(rng: np.random.Generator) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    T[:3, 3] = rng.uniform([0.3, -0.4, 0.0], [0.9, 0.4, 0.5])
    return T


@pytest.mark.parametrize("seed", range(8))
def test_fit_recovers_a_known_gripper_pose_from_noisy_keypoints(seed):
    rng = np.random.default_rng(seed)
    T_true, width_true = _random_pose(rng), rng.uniform(0.005, 0.08)
    keypoints = _synthetic_hand(T_true, width_true, rng, noise=0.001)
    T_fit, width = fit_gripper_to_hand(keypoints)
    assert np.linalg.norm(T_fit[:3, 3] - T_true[:3, 3]) < 0.005
    assert abs(width - width_true) < 0.002
    # The approach axis comes from knuckles ~9 cm away; the closing axis from tips only width + 8 mm apart.
    approach_error, closing_error = np.degrees(
        np.arccos(np.sum(T_fit[:3, 1:3] * T_true[:3, 1:3], axis=0))[::-1]
    )
    assert approach_error < 2.0 and closing_error < 10.0
    np.testing.assert_allclose(T_fit[:3, :3] @ T_fit[:3, :3].T, np.eye(3), atol=1e-12)
    assert np.linalg.det(T_fit[:3, :3]) == pytest.approx(1.0)


def test_fit_clamps_the_width_and_uses_the_wrist_option():
    rng = np.random.default_rng(0)
    T = _random_pose(rng)
    keypoints = _synthetic_hand(T, 0.085, rng, noise=0.0)
    keypoints[8] += (keypoints[8] - keypoints[4]) * 0.5  # fingers spread wider than the stroke
    assert fit_gripper_to_hand(keypoints)[1] == 0.085
    keypoints[0] += 0.015 * T[:3, 0]  # the wrist off the -z axis across the pinch (x)
    T_wrist, _ = fit_gripper_to_hand(keypoints, approach_from="wrist")
    # The approach differs a little from the MCP fit (an offset *along* the pinch (y) would not matter here:
    # with the tips this far apart the closing axis is the tip line, and the approach is orthogonalised).
    T_mcp, _ = fit_gripper_to_hand(keypoints)
    np.testing.assert_allclose(T_wrist[:3, 3], T_mcp[:3, 3])
    assert 1 < np.degrees(np.arccos(T_wrist[:3, 2] @ T_mcp[:3, 2])) < 10


def test_fit_bad_keypoints_are_errors():
    keypoints = _synthetic_hand(np.eye(4), 0.04, np.random.default_rng(0), noise=0.0)
    keypoints[3, 1] = np.nan
    with pytest.raises(ValueError, match="keypoints contain NaN"):
        fit_gripper_to_hand(keypoints)
    with pytest.raises(ValueError, match=r"keypoints must have shape \(21, 3\)"):
        fit_gripper_to_hand(np.zeros((20, 3)))
    keypoints[3, 1] = 0.0
    keypoints[8] = keypoints[4]
    with pytest.raises(ValueError, match="thumb-tip -> index-tip axis is degenerate"):
        fit_gripper_to_hand(keypoints)


def _turning_tcp_poses(t: np.ndarray, drift: float) -> np.ndarray:
    """(len(t), 4, 4) top-down TCP poses that turn steadily and drift by ``drift`` (m) along x over ``t``."""
    rotations = Rotation.from_rotvec(np.outer(t, [0.4, -0.8, 0.3])) * Rotation.from_euler(
        "x", 180, degrees=True
    )
    poses = np.tile(np.eye(4), (len(t), 1, 1))
    poses[:, :3, :3] = rotations.as_matrix()
    poses[:, :3, 3] = np.stack([0.5 + drift * t, drift / 2 * np.sin(3 * t), 0.3 - drift / 2 * t], 1)
    return poses


def test_sequence_smoothing_reduces_jitter_and_carries_missing_frames_forward():
    rng = np.random.default_rng(5)
    num_frames = 60
    t = np.linspace(0, 1, num_frames)
    poses = _turning_tcp_poses(t, drift=0.2)
    widths = 0.06 - 0.04 * t
    keypoints = np.stack(
        [_synthetic_hand(p, s, rng, noise=0.003) for p, s in zip(poses, widths, strict=True)]
    )

    raw_T, raw_s = fit_gripper_to_hand_sequence(keypoints, smoothing=0)
    smooth_T, smooth_s = fit_gripper_to_hand_sequence(keypoints, smoothing=2.0)

    def errors(T, s):
        position = np.linalg.norm(T[:, :3, 3] - poses[:, :3, 3], axis=1)
        angle = (
            Rotation.from_matrix(T[:, :3, :3]).inv() * Rotation.from_matrix(poses[:, :3, :3])
        ).magnitude()
        return (
            np.sqrt((position**2).mean()),
            np.sqrt((angle**2).mean()),
            np.sqrt(((s - widths) ** 2).mean()),
        )

    for raw, smooth in zip(errors(raw_T, raw_s), errors(smooth_T, smooth_s), strict=True):
        assert smooth < 0.7 * raw

    keypoints[[0, 1, 10, 11]] = np.nan
    filled_T, filled_s = fit_gripper_to_hand_sequence(keypoints, smoothing=0)
    np.testing.assert_array_equal(filled_T[0], filled_T[2])  # leading gap takes the first observed frame
    np.testing.assert_array_equal(filled_T[11], filled_T[9])  # later gaps carry the last observed frame
    assert filled_s[10] == filled_s[9]
    with pytest.raises(ValueError, match="all 60 frames are missing"):
        fit_gripper_to_hand_sequence(np.full_like(keypoints, np.nan))


def _mano_like_hand(T_tcp: np.ndarray, tip_distance: float, knuckle_offset: float) -> np.ndarray:
    """A hand whose index/middle knuckles sit ``knuckle_offset`` towards the index tip along the pinch (real
    hands: the knuckles are on the index side, not centred between thumb and index)."""
    local = np.zeros((21, 3)) + [0.0, 0.0, -0.05]
    local[8] = [0.0, tip_distance / 2, 0.0]  # index tip
    local[4] = [0.0, -tip_distance / 2, 0.0]  # thumb tip
    local[5] = [0.01, 0.02 + knuckle_offset, -0.09]  # index MCP
    local[9] = [-0.01, -0.02 + knuckle_offset, -0.09]  # middle MCP
    local[0] = [0.0, knuckle_offset, -0.17]  # wrist
    return local @ T_tcp[:3, :3].T + T_tcp[:3, 3]


@pytest.mark.parametrize("tip_distance", [0.01, 0.02, 0.03, 0.045, 0.06, 0.075, 0.09])
def test_fitted_pads_land_on_the_fingertips_of_hands_with_offset_knuckles(tip_distance):
    rng = np.random.default_rng(int(tip_distance * 1000))
    T = _random_pose(rng)
    keypoints = _mano_like_hand(T, tip_distance, knuckle_offset=tip_distance / 2)
    T_fit, width = fit_gripper_to_hand(keypoints)
    pads = GripperTemplate().pad_centers(width) @ T_fit[:3, :3].T + T_fit[:3, 3]  # left, right
    error = np.linalg.norm(pads - keypoints[[8, 4]], axis=1).max()
    clamped = np.clip(tip_distance - 0.008, 0.0, 0.085) != tip_distance - 0.008
    assert error < (0.005 if not clamped else 0.005 + tip_distance / 2)
    if tip_distance >= 0.06 and not clamped:  # the closing axis is the tip line: the pads are on the tips
        assert error < 1e-9
    # the approach stays orthogonal to the closing axis and close to the knuckles' direction
    np.testing.assert_allclose(T_fit[:3, :3] @ T_fit[:3, :3].T, np.eye(3), atol=1e-12)
    assert np.degrees(np.arccos(T_fit[:3, 2] @ T[:3, 2])) < 30


def test_sequence_smoothing_applies_to_hands_with_offset_knuckles():
    """The fingertip fit (closing axis on the tip line) keeps the temporal smoothing: on a moving, closing
    MANO-like hand (knuckles offset by half the tip distance) noise is smoothed out, and on the noise-free
    sequence the smoothed pads stay within 5 mm of the fingertips."""
    rng = np.random.default_rng(7)
    num_frames = 80
    t = np.linspace(0, 1, num_frames)
    poses = _turning_tcp_poses(t, drift=0.1)
    tip_distances = 0.08 - 0.05 * t  # through the tip-line blend (6 cm -> 3 cm)
    clean = np.stack(
        [_mano_like_hand(p, d, knuckle_offset=d / 2) for p, d in zip(poses, tip_distances, strict=True)]
    )
    noisy = clean + rng.normal(0.0, 0.003, clean.shape)
    template = GripperTemplate()

    def pad_errors(T, widths):
        pads = np.stack(
            [template.pad_centers(s) @ R[:3, :3].T + R[:3, 3] for R, s in zip(T, widths, strict=True)]
        )
        return np.linalg.norm(pads - clean[:, [8, 4]], axis=2).max(axis=1)

    smooth_clean_T, smooth_clean_s = fit_gripper_to_hand_sequence(clean, smoothing=2.0)
    assert pad_errors(smooth_clean_T, smooth_clean_s).max() < 0.005
    ref_T, ref_s = fit_gripper_to_hand_sequence(clean, smoothing=0)  # the per-frame fingertip fit

    def errors(T, s):  # RMS position / angle / width error against the noise-free per-frame fit
        position = np.linalg.norm(T[:, :3, 3] - ref_T[:, :3, 3], axis=1)
        angle = (
            Rotation.from_matrix(T[:, :3, :3]).inv() * Rotation.from_matrix(ref_T[:, :3, :3])
        ).magnitude()
        return [np.sqrt((e**2).mean()) for e in (position, angle, s - ref_s)]

    def jitter(T, s):  # RMS second differences of position, rotation steps and width
        steps = Rotation.from_matrix(T[1:, :3, :3]) * Rotation.from_matrix(T[:-1, :3, :3]).inv()
        return [
            np.sqrt((np.diff(x, 2, axis=0) ** 2).sum(-1).mean())
            for x in (T[:, :3, 3], steps.as_rotvec(), s[:, None])
        ]

    raw_T, raw_s = fit_gripper_to_hand_sequence(noisy, smoothing=0)
    smooth_T, smooth_s = fit_gripper_to_hand_sequence(noisy, smoothing=2.0)
    for raw, smooth in zip(errors(raw_T, raw_s), errors(smooth_T, smooth_s), strict=True):
        assert smooth < 0.6 * raw
    for raw, smooth in zip(jitter(raw_T, raw_s), jitter(smooth_T, smooth_s), strict=True):
        assert smooth < 0.2 * raw
    assert np.median(pad_errors(smooth_T, smooth_s)) < np.median(pad_errors(raw_T, raw_s))
