"""Tiny synthetic datasets in the exact on-disk layouts the converters read (DexYCB, TACO, OakInk, OakInk2,
own RealSense recordings), built around an analytic hand whose fingertips are known.

Every writer returns a :class:`Truth` with what a correct conversion must reproduce: the hand keypoints per
frame in the camera frame, the intrinsics, the camera pose and the image size.
"""

from __future__ import annotations

import json
import pickle
from dataclasses import dataclass, field
from pathlib import Path

import av
import cv2
import numpy as np
import torch
import yaml
from pycocotools import mask as coco_mask
from scipy.spatial.transform import Rotation

# Analytic right hand in its own frame (x radial, y thumb -> index, z distal; wrist at the origin, metres).
# The thumb and index tips sit at PINCH_CENTER -/+ aperture / 2 * y, so their distance is the aperture.
PINCH_CENTER = np.array([0.01, 0.0, 0.15])
FINGER_MCPS = {5: (0.02, 0.0, 0.09), 9: (0.0, 0.0, 0.095), 13: (-0.018, 0.0, 0.089), 17: (-0.035, 0.0, 0.08)}
THUMB_CMC = np.array([0.025, -0.02, 0.03])
HAND_DEPTH_M = 0.5
MARKER_RGB = (255, 0, 0)  # painted on the index-tip pixel of every RGB frame
BACKGROUND_RGB = (40, 90, 160)


def hand_keypoints(aperture: float) -> np.ndarray:
    """(21, 3) OpenPose-order keypoints of the analytic hand with the given thumb-index tip distance."""
    thumb_tip = PINCH_CENTER - [0.0, aperture / 2, 0.0]
    index_tip = PINCH_CENTER + [0.0, aperture / 2, 0.0]
    keypoints = np.zeros((21, 3))
    for j, t in zip(range(1, 5), (0.0, 1 / 3, 2 / 3, 1.0), strict=True):
        keypoints[j] = THUMB_CMC + t * (thumb_tip - THUMB_CMC)
    for base, mcp in FINGER_MCPS.items():
        mcp = np.asarray(mcp)
        tip = index_tip if base == 5 else mcp + [0.0, 0.0, 0.07]
        for j, t in zip(range(base, base + 4), (0.0, 1 / 3, 2 / 3, 1.0), strict=True):
            keypoints[j] = mcp + t * (tip - mcp)
    return keypoints


def hand_pose_in_camera(frame: int) -> np.ndarray:
    """T_cam_hand: the hand 0.5 m in front of the camera, moving slightly and turning with the frame index."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [0.3 + 0.05 * frame, -0.2, 0.1 * frame]).as_matrix()
    T[:3, 3] = [0.02 * frame - 0.03, 0.01, HAND_DEPTH_M - 0.1]
    return T


def transform(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ T[:3, :3].T + T[:3, 3]


def project(points_cam: np.ndarray, K: np.ndarray) -> np.ndarray:
    uvw = points_cam @ K.T
    return uvw[:, :2] / uvw[:, 2:3]


def camera_intrinsics(width: int, height: int) -> np.ndarray:
    f = 0.95 * width
    return np.array(
        [[f, 0.0, width / 2 - 0.5 + 3.0], [0.0, f * 1.01, height / 2 - 0.5 - 2.0], [0.0, 0.0, 1.0]]
    )


def camera_pose_in_world(camera_index: int) -> np.ndarray:
    """T_world_cam of the fixture's camera ``camera_index``."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [0.1, 0.4 * camera_index, -0.05]).as_matrix()
    T[:3, 3] = [0.3 * camera_index, -0.1, 0.05]
    return T


def render_rgb(width: int, height: int, keypoints_cam: np.ndarray | None, K: np.ndarray) -> np.ndarray:
    """Flat background with the index-tip pixel (and its 5x5 neighbourhood, which survives JPEG's chroma
    subsampling) painted MARKER_RGB."""
    rgb = np.empty((height, width, 3), dtype=np.uint8)
    rgb[:] = BACKGROUND_RGB
    if keypoints_cam is not None:
        u, v = np.round(project(keypoints_cam[8:9], K)[0]).astype(int)
        rgb[max(v - 2, 0) : v + 3, max(u - 2, 0) : u + 3] = MARKER_RGB
    return rgb


def hand_box_mask(keypoints_cam: np.ndarray, K: np.ndarray, width: int, height: int) -> np.ndarray:
    uv = project(keypoints_cam, K)
    (u0, v0), (u1, v1) = np.floor(uv.min(axis=0)).astype(int), np.ceil(uv.max(axis=0)).astype(int)
    mask = np.zeros((height, width), dtype=bool)
    mask[max(v0, 0) : max(v1 + 1, 0), max(u0, 0) : max(u1 + 1, 0)] = True
    return mask


def write_rgb(path: Path, rgb: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    params = [cv2.IMWRITE_JPEG_QUALITY, 100] if path.suffix == ".jpg" else []
    cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), params)


@dataclass
class Truth:
    """What the converted dataset must contain, per episode key."""

    keypoints_cam: dict[str, list[np.ndarray]] = field(default_factory=dict)  # kept frames, in order
    K: dict[str, np.ndarray] = field(default_factory=dict)
    T_world_cam: dict[str, np.ndarray] = field(default_factory=dict)
    image_size: tuple[int, int] = (0, 0)  # (H, W) of the source images
    tasks: dict[str, str] = field(default_factory=dict)


# --- DexYCB

DEXYCB_SERIALS = ("836212060125", "839512060362")
DEXYCB_SEQUENCE = "20200709-subject-01/20200709_141754"
DEXYCB_CALIBRATION_ID = "20200702_151821"


def write_dexycb(
    root: Path,
    num_frames: int = 7,
    missing_hand_frames: tuple[int, ...] = (0,),
    apertures: tuple[float, ...] = (0.05, 0.03, 0.02, 0.004, 0.06, 0.04, 0.12),
    depth_units_per_metre: float = 1000.0,
    num_sequences: int = 1,
) -> Truth:
    """DexYCB layout, 640x480, 30 fps: kept frames at the default 10 fps are 0, 3, 6 (frame 0 has
    no hand yet: the kept frames 3 and 6 are one continuous episode)."""
    width, height = 640, 480
    truth = Truth(image_size=(height, width))
    calibration = root / "calibration"
    (calibration / "intrinsics").mkdir(parents=True, exist_ok=True)
    extrinsics = {}
    for camera_index, serial in enumerate(DEXYCB_SERIALS):
        K = camera_intrinsics(width, height)
        color = {"fx": float(K[0, 0]), "fy": float(K[1, 1]), "ppx": float(K[0, 2]), "ppy": float(K[1, 2])}
        (calibration / "intrinsics" / f"{serial}_{width}x{height}.yml").write_text(
            yaml.safe_dump({"serial": serial, "color": color, "depth": color})
        )
        extrinsics[serial] = camera_pose_in_world(camera_index)[:3].reshape(-1).tolist()
    extrinsics_dir = calibration / f"extrinsics_{DEXYCB_CALIBRATION_ID}"
    extrinsics_dir.mkdir(parents=True, exist_ok=True)
    (extrinsics_dir / "extrinsics.yml").write_text(
        yaml.safe_dump(
            {
                "extrinsics": {**extrinsics, "apriltag": np.eye(4)[:3].reshape(-1).tolist()},
                "master": DEXYCB_SERIALS[0],
            }
        )
    )
    for sequence_index in range(num_sequences):
        sequence = root / DEXYCB_SEQUENCE.replace("141754", f"1417{54 + sequence_index:02d}")
        sequence.mkdir(parents=True, exist_ok=True)
        meta = {
            "serials": list(DEXYCB_SERIALS),
            "num_frames": num_frames,
            "ycb_ids": [2, 14],
            "ycb_grasp_ind": 1,
            "mano_sides": ["right"],
            "mano_calib": ["20200709-subject-01_right"],
            "extrinsics": DEXYCB_CALIBRATION_ID,
        }
        (sequence / "meta.yml").write_text(yaml.safe_dump(meta))
        # World-frame hand, seen by both cameras.
        T_world_hand = [camera_pose_in_world(0) @ hand_pose_in_camera(f) for f in range(num_frames)]
        for camera_index, serial in enumerate(DEXYCB_SERIALS):
            key = f"{sequence.relative_to(root).as_posix()}/{serial}"
            K = camera_intrinsics(width, height)
            T_world_cam = camera_pose_in_world(camera_index)
            truth.K[key], truth.T_world_cam[key], truth.keypoints_cam[key] = K, T_world_cam, []
            truth.tasks[key] = "pick up the mug"
            for frame in range(num_frames):
                keypoints_cam = transform(
                    np.linalg.inv(T_world_cam) @ T_world_hand[frame], hand_keypoints(apertures[frame])
                )
                has_hand = frame not in missing_hand_frames
                if frame % 3 == 0 and has_hand:
                    truth.keypoints_cam[key].append(keypoints_cam)
                camera_dir = sequence / serial
                write_rgb(camera_dir / f"color_{frame:06d}.jpg", render_rgb(width, height, keypoints_cam, K))
                depth = np.full((height, width), np.median(keypoints_cam[:, 2]) * depth_units_per_metre)
                cv2.imwrite(
                    str(camera_dir / f"aligned_depth_to_color_{frame:06d}.png"),
                    np.round(depth).astype(np.uint16),
                )
                seg = np.zeros((height, width), dtype=np.uint8)
                seg[hand_box_mask(keypoints_cam, K, width, height)] = 255
                joint_3d = (
                    keypoints_cam[None].astype(np.float32) if has_hand else -np.ones((1, 21, 3), np.float32)
                )
                joint_2d = (
                    project(keypoints_cam, K)[None].astype(np.float32)
                    if has_hand
                    else -np.ones((1, 21, 2), np.float32)
                )
                np.savez_compressed(
                    camera_dir / f"labels_{frame:06d}.npz",
                    seg=seg if has_hand else np.zeros_like(seg),
                    pose_y=np.zeros((2, 3, 4), np.float32),
                    pose_m=np.zeros((1, 51), np.float32),
                    joint_3d=joint_3d,
                    joint_2d=joint_2d,
                )
    return truth


# --- fake MANO


def fake_mano_fn(pose: np.ndarray, betas: np.ndarray, side: str) -> np.ndarray:
    """Stand-in for a MANO layer (wrist-centred joints, metres): the analytic hand rotated by the global
    axis-angle ``pose[0]``, with aperture 0.02 + ``pose[1, 0]`` (the first finger joint's x rotation)."""
    pose = np.asarray(pose).reshape(16, 3)
    return hand_keypoints(0.02 + pose[1, 0]) @ Rotation.from_rotvec(pose[0]).as_matrix().T


def fake_mano_pose(T_world_hand: np.ndarray, aperture: float) -> np.ndarray:
    """(16, 3) axis-angle pose: ``fake_mano_fn`` of it is the analytic hand rotated like ``T_world_hand``."""
    pose = np.zeros((16, 3))
    pose[0] = Rotation.from_matrix(T_world_hand[:3, :3]).as_rotvec()
    pose[1, 0] = aperture - 0.02
    return pose


def write_video(path: Path, frames: list[np.ndarray], codec: str, pixel_format: str, fps: int = 30) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with av.open(str(path), "w") as container:
        stream = container.add_stream(codec, rate=fps)
        stream.height, stream.width = frames[0].shape[:2]
        if codec == "libx264":
            stream.pix_fmt = "yuv444p"
            stream.options = {"crf": "0"}
        else:
            stream.pix_fmt = pixel_format
        source_format = "rgb24" if frames[0].ndim == 3 else "gray16le"
        for frame in frames:
            for packet in stream.encode(av.VideoFrame.from_ndarray(frame, format=source_format)):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)


# --- TACO

TACO_TRIPLET = "(dust, roller, pan)"
TACO_SEQUENCE = "20230927_032"
TACO_SERIAL = "22139908"


def write_taco(
    root: Path,
    num_frames: int = 4,
    apertures: tuple[float, ...] = (0.05, 0.03, 0.02, 0.07),
    depth_units_per_metre: float = 4000.0,
    width: int = 64,
    height: int = 48,
) -> Truth:
    """TACO layout with one allocentric camera and the egocentric RGB-D camera; kept frames 0, 3."""
    truth = Truth(image_size=(height, width))
    seq = Path(TACO_TRIPLET) / TACO_SEQUENCE
    T_world_hand = [camera_pose_in_world(0) @ hand_pose_in_camera(f) for f in range(num_frames)]
    left_offset = np.eye(4)
    left_offset[:3, 3] = [-0.15, 0.0, 0.0]
    hands = {"right": T_world_hand, "left": [left_offset @ T for T in T_world_hand]}
    poses_dir = root / "Hand_Poses" / seq
    poses_dir.mkdir(parents=True)
    for side, poses in hands.items():
        data = {
            f"{f:05d}": {
                "hand_pose": torch.tensor(
                    fake_mano_pose(poses[f], apertures[f]).reshape(48), dtype=torch.float32
                ),
                "hand_trans": torch.tensor(poses[f][:3, 3], dtype=torch.float32),
            }
            for f in range(num_frames)
        }
        (poses_dir / f"{side}_hand.pkl").write_bytes(pickle.dumps(data))
        (poses_dir / f"{side}_hand_shape.pkl").write_bytes(pickle.dumps({"hand_shape": torch.zeros(1, 10)}))
    K = camera_intrinsics(width, height)
    cameras = {TACO_SERIAL: camera_pose_in_world(0), "egocentric": camera_pose_in_world(0)}
    calibration = {}
    for camera, T_world_cam in cameras.items():
        key = f"{seq.as_posix()}/{camera}"
        truth.K[key], truth.T_world_cam[key], truth.tasks[key] = (
            K,
            T_world_cam,
            "dust the pan with the roller",
        )
        truth.keypoints_cam[key] = []
        frames, depths = [], []
        for f in range(num_frames):
            keypoints_cam = transform(
                np.linalg.inv(T_world_cam) @ T_world_hand[f], hand_keypoints(apertures[f])
            )
            if f % 3 == 0:
                truth.keypoints_cam[key].append(keypoints_cam)
            frames.append(render_rgb(width, height, keypoints_cam, K))
            depths.append(
                np.full((height, width), np.median(keypoints_cam[:, 2]) * depth_units_per_metre, np.uint16)
            )
        if camera == "egocentric":
            write_video(root / "Egocentric_RGB_Videos" / seq / "color.mp4", frames, "libx264", "yuv444p")
            write_video(
                root / "Egocentric_Depth_Videos" / seq / "egocentric_depth.avi", depths, "ffv1", "gray16le"
            )
            params = root / "Egocentric_Camera_Parameters" / seq
            params.mkdir(parents=True)
            np.savetxt(params / "egocentric_intrinsic.txt", K)
            np.save(
                params / "egocentric_frame_extrinsic.npy", np.stack([np.linalg.inv(T_world_cam)] * num_frames)
            )
        else:
            write_video(root / "Allocentric_RGB_Videos" / seq / f"{camera}.mp4", frames, "libx264", "yuv444p")
            T_cam_world = np.linalg.inv(T_world_cam)
            calibration[camera] = {
                "K": K.reshape(-1).tolist(),
                "R": T_cam_world[:3, :3].reshape(-1).tolist(),
                "T": T_cam_world[:3, 3].tolist(),
                "imgSize": [width, height],
            }
    calibration_path = root / "Allocentric_Camera_Parameters" / seq / "calibration.json"
    calibration_path.parent.mkdir(parents=True)
    calibration_path.write_text(json.dumps(calibration))
    return truth


# --- OakInk

OAKINK_SEQUENCE = "A01001_0002_0000/2021-09-26-19-59-58"


def write_oakink(
    root: Path, num_frames: int = 4, apertures: tuple[float, ...] = (0.05, 0.03, 0.09, 0.02)
) -> Truth:
    """OakInk image layout, one camera (north_east_color, id 0), 848x480 PNG; kept frames 0, 3."""
    width, height = 848, 480
    truth = Truth(image_size=(height, width))
    anno = root / "image" / "anno"
    for kind in ("hand_j", "cam_intr", "general_info"):
        (anno / kind).mkdir(parents=True, exist_ok=True)
    K = camera_intrinsics(width, height)
    T_world_cam = camera_pose_in_world(0)
    key = f"{OAKINK_SEQUENCE}/north_east_color/subject0"
    truth.K[key], truth.T_world_cam[key], truth.keypoints_cam[key] = K, T_world_cam, []
    truth.tasks[key] = "hold the object A01001"
    entries = []
    for f in range(num_frames):
        frame = 10 + f  # OakInk frame numbers need not start at 0
        entry = [OAKINK_SEQUENCE, 0, frame, 0]
        entries.append(entry)
        info = "__".join(str(x) for x in entry).replace("/", "__")
        keypoints_cam = transform(hand_pose_in_camera(f), hand_keypoints(apertures[f]))
        if f % 3 == 0:
            truth.keypoints_cam[key].append(keypoints_cam)
        (anno / "hand_j" / f"{info}.pkl").write_bytes(pickle.dumps(keypoints_cam.astype(np.float32)))
        (anno / "cam_intr" / f"{info}.pkl").write_bytes(pickle.dumps(K.astype(np.float32)))
        general_info = {
            "cam_extr": torch.tensor(np.linalg.inv(T_world_cam), dtype=torch.float32),
            "cam_intr": torch.tensor(K, dtype=torch.float32),
            "hand_anno": {
                "hand_pose": torch.zeros(16, 4),
                "hand_shape": torch.zeros(10),
                "hand_tsl": torch.zeros(3),
            },
        }
        (anno / "general_info" / f"{info}.pkl").write_bytes(pickle.dumps(general_info))
        image_path = root / "image" / "stream_release_v2" / OAKINK_SEQUENCE / f"north_east_color_{frame}.png"
        write_rgb(image_path, render_rgb(width, height, keypoints_cam, K))
    (anno / "seq_all.json").write_text(json.dumps(entries))
    return truth


# --- OakInk2

OAKINK2_SEQ_KEY = "scene_01__A001++seq__0123456789abcdef__2023-04-20-15-30-12"
OAKINK2_SERIAL, OAKINK2_CAMERA = "037522251142", "allocentric_top"


def write_oakink2(
    root: Path,
    num_frames: int = 8,
    apertures: tuple[float, ...] = (0.05, 0.03, 0.02, 0.07, 0.04, 0.06, 0.03, 0.05),
) -> Truth:
    """OakInk2 layout, one camera, 848x480 JPEG, two right-hand primitives (the first and second half of the
    frames 100, 101, ...; by default 100-103 and 104-107)."""
    width, height = 848, 480
    truth = Truth(image_size=(height, width))
    K = camera_intrinsics(width, height)
    T_world_cam = camera_pose_in_world(1)
    frame_ids = list(range(100, 100 + num_frames))
    raw_mano, cam_intr, cam_extr = {}, {}, {}
    half = num_frames // 2
    segments = [(100, 99 + half, "open the lid"), (100 + half, 99 + num_frames, "pour the water")]
    segment_keys = [f"{OAKINK2_SEQ_KEY}/{OAKINK2_CAMERA}/{first}-{last}" for first, last, _ in segments]
    for key, (_, _, task) in zip(segment_keys, segments, strict=True):
        truth.K[key], truth.T_world_cam[key], truth.keypoints_cam[key], truth.tasks[key] = (
            K,
            T_world_cam,
            [],
            task,
        )
    for f, fid in enumerate(frame_ids):
        T_world_hand = T_world_cam @ hand_pose_in_camera(f)
        pose = fake_mano_pose(T_world_hand, apertures[f])
        quats = Rotation.from_rotvec(pose).as_quat(scalar_first=True)  # (16, 4) w, x, y, z
        mano = {}
        for prefix, offset in (("rh", 0.0), ("lh", -0.2)):
            mano[f"{prefix}__pose_coeffs"] = torch.tensor(quats[None], dtype=torch.float32)
            mano[f"{prefix}__tsl"] = torch.tensor(
                (T_world_hand[:3, 3] + [offset, 0, 0])[None], dtype=torch.float32
            )
            mano[f"{prefix}__betas"] = torch.zeros(1, 10)
        raw_mano[fid] = mano
        cam_intr[fid] = K.astype(np.float32)
        cam_extr[fid] = np.linalg.inv(T_world_cam).astype(np.float32)
        keypoints_cam = transform(hand_pose_in_camera(f), hand_keypoints(apertures[f]))
        for key, (first, last, _) in zip(segment_keys, segments, strict=True):
            if first <= fid <= last and (fid - first) % 3 == 0:
                truth.keypoints_cam[key].append(keypoints_cam)
        write_rgb(
            root / "data" / OAKINK2_SEQ_KEY / OAKINK2_SERIAL / f"{fid}.jpg",
            render_rgb(width, height, keypoints_cam, K),
        )
    anno = {
        "cam_def": {OAKINK2_SERIAL: OAKINK2_CAMERA},
        "cam_selection": [OAKINK2_CAMERA],
        "frame_id_list": frame_ids,
        "cam_intr": {OAKINK2_CAMERA: cam_intr},
        "cam_extr": {OAKINK2_CAMERA: cam_extr},
        "mocap_frame_id_list": frame_ids,
        "obj_list": ["O02@0001"],
        "obj_transf": {},
        "raw_smplx": {},
        "raw_mano": raw_mano,
    }
    (root / "anno_preview").mkdir(parents=True)
    (root / "anno_preview" / f"{OAKINK2_SEQ_KEY}.pkl").write_bytes(pickle.dumps(anno))
    desc = {str((None, (first, last))): {"seg_desc": task} for first, last, task in segments}
    desc[str(((100, 106), None))] = {"seg_desc": "hold the bottle"}  # a left-hand primitive
    (root / "program" / "desc_info").mkdir(parents=True)
    (root / "program" / "desc_info" / f"{OAKINK2_SEQ_KEY}.json").write_text(json.dumps(desc))
    return truth


# --- own RealSense (POEM)


def write_human_rgbd(root: Path, num_frames: int = 6, width: int = 64, height: int = 48) -> Truth:
    """Two episodes of own RGB-D recordings (30 fps): POEM keypoints, Grounded-SAM2 masks (tracking .npy for
    the first episode, image-demo RLE JSON for the second), a robot calibration for the first one."""
    truth = Truth(image_size=(height, width))
    K = camera_intrinsics(width, height)
    intrinsics = {
        "width": width,
        "height": height,
        "fx": K[0, 0],
        "fy": K[1, 1],
        "ppx": K[0, 2],
        "ppy": K[1, 2],
    }
    apertures = np.linspace(0.08, 0.02, num_frames)
    for episode_index, name in enumerate(("play_000", "play_001")):
        episode = root / name
        (episode / "poem").mkdir(parents=True)
        (episode / "intrinsics.json").write_text(json.dumps(intrinsics))
        (episode / "meta.json").write_text(json.dumps({"task": f"free motion {episode_index}", "fps": 30}))
        T_base_cam = camera_pose_in_world(1) if episode_index == 0 else np.eye(4)
        if episode_index == 0:
            calibration = {"cameras": {"front": {"T_base_cam": T_base_cam.reshape(-1).tolist(), "K": None}}}
            (episode / "calibration.json").write_text(json.dumps(calibration))
        truth.K[name], truth.T_world_cam[name], truth.keypoints_cam[name] = K, T_base_cam, []
        truth.tasks[name] = f"free motion {episode_index}"
        for f in range(num_frames):
            stem = f"{f:06d}"
            keypoints_cam = transform(hand_pose_in_camera(f), hand_keypoints(apertures[f]))
            if f % 3 == 0:
                truth.keypoints_cam[name].append(keypoints_cam)
            write_rgb(episode / "color" / f"{stem}.png", render_rgb(width, height, keypoints_cam, K))
            (episode / "depth").mkdir(exist_ok=True)
            depth = np.full((height, width), np.median(keypoints_cam[:, 2]) * 1000.0, np.uint16)
            cv2.imwrite(str(episode / "depth" / f"{stem}.png"), depth)
            np.savez(episode / "poem" / f"{stem}.npz", pred_joints_3d=keypoints_cam[None].astype(np.float32))
            mask = hand_box_mask(keypoints_cam, K, width, height)
            if episode_index == 0:
                ids = np.zeros((height, width), np.uint16)
                ids[mask] = 1
                ids[:2, :2] = 2  # a tracked object that is not part of the hand
                (episode / "mask_data").mkdir(exist_ok=True)
                (episode / "json_data").mkdir(exist_ok=True)
                np.save(episode / "mask_data" / f"mask_{stem}.npy", ids)
                labels = {
                    "1": {"instance_id": 1, "class_name": "hand"},
                    "2": {"instance_id": 2, "class_name": "cup"},
                }
                (episode / "json_data" / f"mask_{stem}.json").write_text(json.dumps({"labels": labels}))
            else:
                rle = coco_mask.encode(np.asfortranarray(mask.astype(np.uint8)))
                annotation = {
                    "class_name": "hand",
                    "bbox": [0, 0, 1, 1],
                    "segmentation": {"size": [height, width], "counts": rle["counts"].decode()},
                    "score": 0.9,
                }
                result = {
                    "annotations": [annotation],
                    "box_format": "xyxy",
                    "img_width": width,
                    "img_height": height,
                }
                (episode / "masks").mkdir(exist_ok=True)
                (episode / "masks" / f"{stem}.json").write_text(json.dumps(result))
    return truth


# --- reading converted datasets back


def read_episodes(root: Path, repo_id: str = "local/test") -> list[dict[str, np.ndarray]]:
    """Every episode of a LeRobotDataset as {key: (T, ...) array} (images HWC uint8 / float, task strings)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    dataset = LeRobotDataset(repo_id, root=root)
    episodes: dict[int, dict[str, list]] = {}
    for index in range(len(dataset)):
        item = dataset[index]
        episode = episodes.setdefault(int(item["episode_index"]), {})
        for key, value in item.items():
            if isinstance(value, torch.Tensor):
                value = value.numpy()
                if value.ndim == 3:
                    value = np.moveaxis(value, 0, -1)
            episode.setdefault(key, []).append(value)
    return [
        {key: values if key == "task" else np.stack(values) for key, values in episodes[e].items()}
        for e in sorted(episodes)
    ]


def assert_contract_valid(root: Path, repo_id: str = "local/test") -> None:
    """The dataset passes ``lidea-validate-dataset``."""
    from lerobot_lidea.dataset.validate import summarise, validate_dataset

    violations = validate_dataset(repo_id, root)
    assert not violations, summarise(violations, 10)


# --- a Flexiv recording made with lerobot-record (raw robot features)

RECORDING_REPO = "local/flexiv_recording"


def write_arm_recording(
    root: Path,
    num_frames: int = 4,
    width: int = 64,
    height: int = 48,
    urdf: Path | None = None,
    start_joints: np.ndarray | None = None,
    robot_type: str = "flexiv_rizon4",
) -> dict:
    """One episode of an arm's raw ``lerobot-record`` features (default the Flexiv Rizon 4 of ``urdf=None``):
    the raw state (TCP, the URDF's joints, K, T_base_cam), depth, and joint-mode actions (joints + width)."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_lidea.dataset.contract import DEFAULT_CAMERA, HOME_JOINTS_RAD
    from lerobot_lidea.dataset.raw_arm_layout import joint_action_names, raw_state_names
    from lerobot_lidea.geometry.robot_model import robot_model
    from lerobot_lidea.geometry.rotations import pose_to_tcp_vector

    kinematics = robot_model(urdf)
    state_names = raw_state_names(kinematics.joint_names, [DEFAULT_CAMERA])
    action_names = joint_action_names(kinematics.joint_names)
    hwc = ["height", "width", "channels"]
    features = {
        "observation.images.front": {"dtype": "image", "shape": (height, width, 3), "names": hwc},
        "observation.images.front_depth": {
            "dtype": "image",
            "shape": (height, width, 1),
            "names": hwc,
            "info": {"is_depth_map": True},
        },
        "observation.state": {"dtype": "float32", "shape": (len(state_names),), "names": state_names},
        "action": {"dtype": "float32", "shape": (len(action_names),), "names": action_names},
    }
    dataset = LeRobotDataset.create(
        RECORDING_REPO, 10, features, root=root, robot_type=robot_type, use_videos=False
    )
    start = HOME_JOINTS_RAD if start_joints is None else np.asarray(start_joints, dtype=float)
    joints = [start + 0.03 * t for t in range(num_frames + 1)]
    widths = np.linspace(0.08, 0.02, num_frames + 1)
    K, T_base_cam = camera_intrinsics(width, height), camera_pose_in_world(1)
    for t in range(num_frames):
        tcp = pose_to_tcp_vector(kinematics.tcp_pose(joints[t]), widths[t])
        state = np.concatenate([tcp, joints[t], K.reshape(-1), T_base_cam.reshape(-1)])
        dataset.add_frame(
            {
                "observation.images.front": np.full((height, width, 3), (30 * t) % 256, np.uint8),
                "observation.images.front_depth": np.full((height, width, 1), 800 + t, np.uint16),
                "observation.state": state.astype(np.float32),
                "action": np.concatenate([joints[t + 1], [widths[t + 1]]]).astype(np.float32),
                "task": "stack the cubes",
            }
        )
    dataset.save_episode()
    dataset.finalize()
    return {"joints": joints, "widths": widths, "K": K, "T_base_cam": T_base_cam}
