"""RobotFilter speed and accuracy on MuJoCo-rendered RGB-D frames of the Rizon 4 + 2F-85 over a table.

Measures, single-threaded, in one run:
  * per-frame ``robot_mask`` time at 640x480 and 1280x720 (primitive URDF and an all-mesh variant of it),
    against a naive baseline: per-point distance to the posed robot meshes with open3d's
    ``RaycastingScene.compute_distance`` (scene built per frame, as the configuration changes);
  * the mesh distance-grid trade-off: ``mesh_sdf_pitch`` vs construction time, memory, speed and the
    disagreement with the exact point-to-mesh distance (false negatives: within ``margin`` but kept).
Ground truth for robot / scene points is MuJoCo's segmentation render.

    MUJOCO_GL=osmesa python benchmarks/bench_robot_filter.py [--write-docs]
"""

from __future__ import annotations

import argparse
import os
import re
import tempfile
import time
from functools import partial
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import open3d as o3d  # noqa: E402
import torch  # noqa: E402
import trimesh  # noqa: E402

from lerobot_lidea.geometry import RobotFilter  # noqa: E402
from lerobot_lidea.geometry.unproject import depth_to_points  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
URDF = REPO / "lerobot_lidea" / "assets" / "rizon4_2f85.urdf"
PERFORMANCE_DOC = REPO / "docs" / "performance.md"
SECTION = "## Robot filter"
HOME_Q = np.r_[np.deg2rad([0.0, -40.0, 0.0, 90.0, 0.0, 40.0, 0.0]), 0.02]
CAMERA_EYE, CAMERA_TARGET, CAMERA_FOVY = (1.22, -0.52, 0.74), (0.5, -0.05, 0.08), 42.5  # D415-like placement
RESOLUTIONS = ((640, 480), (1280, 720))
MARGIN = 0.015
PITCHES = (0.003, 0.004, 0.006, 0.008, 0.012)


def mesh_variant(urdf: Path, out_dir: Path) -> Path:
    """The URDF with each link's collision primitives replaced by one watertight STL (their union)."""
    robot_filter = RobotFilter.from_urdf(urdf)
    text = urdf.read_text()
    for link in robot_filter.link_names:
        shapes = [s for s in robot_filter.description.shapes if s.link == link]
        if not shapes:
            continue
        parts = []
        for shape in shapes:
            if shape.kind == "box":
                part = trimesh.creation.box(extents=2 * np.asarray(shape.size))
            else:
                part = trimesh.creation.cylinder(shape.size[0], 2 * shape.size[1], sections=48)
            parts.append(part.apply_transform(shape.T_link_shape))
        mesh = trimesh.boolean.union(parts) if len(parts) > 1 else parts[0]
        mesh.export(out_dir / f"{link}.stl")
        block = re.search(rf'<link name="{link}">.*?</link>', text, flags=re.S).group(0)
        meshed = re.sub(r"\s*<collision>.*?</collision>", "", block, flags=re.S)
        collision = f'<collision><geometry><mesh filename="{link}.stl"/></geometry></collision>'
        text = text.replace(block, meshed.replace("</link>", f"  {collision}\n  </link>"))
    path = out_dir / "rizon4_2f85_meshes.urdf"
    path.write_text(text)
    return path


def scene_model(urdf: Path, width: int, height: int) -> mujoco.MjModel:
    text = re.sub(
        r"(<robot\b[^>]*>)",
        rf'\1<mujoco><compiler fusestatic="false" discardvisual="true" meshdir="{urdf.parent}"/></mujoco>',
        urdf.read_text(),
        count=1,
    )
    spec = mujoco.MjSpec.from_string(text)
    world = spec.worldbody
    world.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1.5, 1.5, 0.01])
    for i, (pos, size) in enumerate(
        [
            ((0.45, 0.25, 0.04), (0.04, 0.03, 0.04)),
            ((0.55, -0.3, 0.05), (0.05, 0.05, 0.05)),
            ((0.8, 0.1, 0.03), (0.03, 0.06, 0.03)),
        ]
    ):
        world.add_geom(name=f"box{i}", type=mujoco.mjtGeom.mjGEOM_BOX, pos=pos, size=size)
    world.add_light(pos=[0.0, 0.0, 3.0], dir=[0.0, 0.0, -1.0])
    eye, target = np.array(CAMERA_EYE), np.array(CAMERA_TARGET)
    z = (eye - target) / np.linalg.norm(eye - target)
    x = np.cross([0.0, 0.0, 1.0], z)
    x /= np.linalg.norm(x)
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.stack([x, np.cross(z, x), z], axis=1).flatten())
    world.add_camera(name="front", pos=eye, quat=quat, fovy=CAMERA_FOVY)
    spec.visual.global_.offwidth, spec.visual.global_.offheight = width, height
    return spec.compile()


def render_frames(urdf: Path, configurations: list[np.ndarray], width: int, height: int):
    """[(points_base, is_robot)] per configuration, from MuJoCo depth + segmentation renders."""
    model = scene_model(urdf, width, height)
    data = mujoco.MjData(model)
    f = height / 2 / np.tan(np.deg2rad(CAMERA_FOVY) / 2)
    K = np.array([[f, 0.0, width / 2 - 0.5], [0.0, f, height / 2 - 0.5], [0.0, 0.0, 1.0]])
    frames = []
    with mujoco.Renderer(model, height, width) as renderer:
        for q in configurations:
            data.qpos[:] = np.r_[q, q[-1]]  # right_finger_joint mimics finger_joint
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera="front")
            renderer.enable_depth_rendering()
            depth = renderer.render().copy()
            renderer.disable_depth_rendering()
            renderer.enable_segmentation_rendering()
            segmentation = renderer.render()
            renderer.disable_segmentation_rendering()
            is_geom = segmentation[..., 1] == mujoco.mjtObj.mjOBJ_GEOM
            depth[~is_geom] = 0.0
            is_robot = is_geom & (model.geom_bodyid[np.maximum(segmentation[..., 0], 0)] != 0)
            T_base_cam = np.eye(4)
            T_base_cam[:3, :3] = data.cam_xmat[0].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
            T_base_cam[:3, 3] = data.cam_xpos[0]
            points, pixels = depth_to_points(depth, K, T_base_cam, return_pixel_indices=True)
            frames.append((points, is_robot.ravel()[pixels]))
    return frames


def posed_robot_mesh(robot_filter: RobotFilter, q: np.ndarray) -> trimesh.Trimesh:
    poses = robot_filter.link_poses(q)
    parts = []
    for shape in robot_filter.description.shapes:
        if shape.kind == "mesh":
            part = shape.mesh.copy()
        elif shape.kind == "box":
            part = trimesh.creation.box(extents=2 * np.asarray(shape.size))
        else:
            part = trimesh.creation.cylinder(shape.size[0], 2 * shape.size[1], sections=48)
        parts.append(part.apply_transform(poses[shape.link] @ shape.T_link_shape))
    return trimesh.util.concatenate(parts)


def open3d_distance(robot_filter: RobotFilter, points: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Baseline: exact unsigned distance of every point to the posed robot meshes (one thread)."""
    mesh = posed_robot_mesh(robot_filter, q)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(mesh.vertices.astype(np.float32)), o3d.core.Tensor(mesh.faces.astype(np.uint32))
    )
    return scene.compute_distance(o3d.core.Tensor(points), nthreads=1).numpy()


def median_ms(fn, repeats: int) -> float:
    """Median process CPU time of ``fn()`` in ms (one thread; steadier than wall time under load)."""
    fn()
    times = []
    for _ in range(repeats):
        start = time.process_time()
        fn()
        times.append(time.process_time() - start)
    return 1e3 * float(np.median(times))


def random_configurations(robot_filter: RobotFilter, count: int, seed: int) -> list[np.ndarray]:
    """Configurations around home with the arm clear of the table."""
    rng = np.random.default_rng(seed)
    limits = robot_filter.description.joint_limits
    configurations = [HOME_Q]
    while len(configurations) < count:
        q = np.clip(HOME_Q + rng.uniform(-0.6, 0.6, len(HOME_Q)), limits[:, 0], limits[:, 1])
        poses = robot_filter.link_poses(q)
        if min(poses[link][2, 3] for link in robot_filter.link_names[2:]) > 0.12:
            configurations.append(q)
    return configurations


def speed_table(
    filters: dict[str, RobotFilter], configurations, urdfs: dict[str, Path], repeats: int
) -> list[str]:
    rows = [
        "| description | frame | points (mean) | robot_mask ms/frame | Mpoints/s | open3d baseline "
        "ms/frame | speed-up | robot removed (min) | scene removed (max) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, robot_filter in filters.items():
        for width, height in RESOLUTIONS:
            frames = render_frames(urdfs[name], configurations, width, height)
            ours, baseline, robot_removed, scene_removed = [], [], [], []
            for (points, is_robot), q in zip(frames, configurations, strict=True):
                ours.append(median_ms(partial(robot_filter.robot_mask, points, q), repeats))
                baseline.append(median_ms(partial(open3d_distance, robot_filter, points, q), 1))
                mask = robot_filter.robot_mask(points, q)
                robot_removed.append(mask[is_robot].mean())
                scene_removed.append(mask[~is_robot].mean())
            n_points = np.mean([len(p) for p, _ in frames])
            ms, base_ms = np.mean(ours), np.mean(baseline)
            rows.append(
                f"| {name} | {width}x{height} | {n_points:,.0f} | {ms:.2f} | {n_points / ms / 1e3:.1f} | "
                f"{base_ms:.0f} | {base_ms / ms:.0f}x | {min(robot_removed):.4f} | {max(scene_removed):.4f} |"
            )
            print(rows[-1], flush=True)
    return rows


def pitch_table(mesh_urdf: Path, configurations, repeats: int) -> list[str]:
    rows = [
        "| mesh_sdf_pitch | build s (wall) | grid MB | robot_mask ms (640x480) | false neg. vs exact | "
        "false pos. vs exact | robot removed (min) | scene removed (max) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    frames = render_frames(mesh_urdf, configurations, *RESOLUTIONS[0])
    reference = RobotFilter.from_urdf(mesh_urdf, margin=MARGIN)
    exact = [
        open3d_distance(reference, p, q) <= MARGIN for (p, _), q in zip(frames, configurations, strict=True)
    ]
    for pitch in PITCHES:
        start = time.perf_counter()
        robot_filter = RobotFilter.from_urdf(mesh_urdf, margin=MARGIN, mesh_sdf_pitch=pitch)
        build_s = time.perf_counter() - start
        grid_mb = robot_filter.mesh_grid_nbytes / 2**20
        ms, false_neg, false_pos, robot_removed, scene_removed = [], [], [], [], []
        for (points, is_robot), q, within in zip(frames, configurations, exact, strict=True):
            ms.append(median_ms(partial(robot_filter.robot_mask, points, q), repeats))
            mask = robot_filter.robot_mask(points, q)
            false_neg.append((within & ~mask).sum() / within.sum())
            false_pos.append((~within & mask).sum() / (~within).sum())
            robot_removed.append(mask[is_robot].mean())
            scene_removed.append(mask[~is_robot].mean())
        rows.append(
            f"| {pitch * 1e3:.0f} mm | {build_s:.1f} | {grid_mb:.1f} | {np.mean(ms):.2f} | "
            f"{np.mean(false_neg):.2e} | {np.mean(false_pos):.2e} | {min(robot_removed):.4f} | "
            f"{max(scene_removed):.4f} |"
        )
        print(rows[-1], flush=True)
    return rows


def write_section(lines: list[str]) -> None:
    """Replace (or append) the "Robot filter" section of docs/performance.md, keeping other sections."""
    text = PERFORMANCE_DOC.read_text() if PERFORMANCE_DOC.exists() else "# Performance\n"
    section = "\n".join([SECTION, "", *lines]) + "\n"
    pattern = re.compile(rf"^{re.escape(SECTION)}\n.*?(?=^## |\Z)", flags=re.S | re.M)
    text = pattern.sub(section + "\n", text) if pattern.search(text) else text.rstrip("\n") + "\n\n" + section
    PERFORMANCE_DOC.parent.mkdir(parents=True, exist_ok=True)
    PERFORMANCE_DOC.write_text(text)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--frames", type=int, default=4, help="random configurations (frames) per table")
    parser.add_argument("--repeats", type=int, default=15, help="timed repeats per frame (median)")
    parser.add_argument("--write-docs", action="store_true", help=f"write the results into {PERFORMANCE_DOC}")
    args = parser.parse_args()
    torch.set_num_threads(1)

    with tempfile.TemporaryDirectory() as tmp:
        mesh_urdf = mesh_variant(URDF, Path(tmp))
        urdfs = {"primitives (asset URDF)": URDF, "meshes, pitch 4 mm": mesh_urdf}
        filters = {name: RobotFilter.from_urdf(path, margin=MARGIN) for name, path in urdfs.items()}
        configurations = random_configurations(filters["primitives (asset URDF)"], args.frames, seed=0)
        speed = speed_table(filters, configurations, urdfs, args.repeats)
        pitch = pitch_table(mesh_urdf, configurations, args.repeats)

    lines = [
        "Machine: 2-core x86-64, no GPU, shared with other jobs (measured under load), 2026-12-18. One "
        "thread (`torch.set_num_threads(1)`, open3d `nthreads=1`); times: median process CPU time per frame. "
        f"Margin {MARGIN * 100:.1f} cm; {args.frames} MuJoCo-rendered frames of the Rizon 4 + 2F-85 over a "
        "table with boxes (D415-like view), random configurations around home. "
        "Produced by `benchmarks/bench_robot_filter.py`.",
        "",
        "`RobotFilter.robot_mask` vs. the naive baseline: open3d's exact point-to-mesh distance of every "
        "point to the posed robot meshes (scene rebuilt per frame). Robot / scene removed: fractions of the "
        "points of rendered robot / other pixels that the filter removes (truth: MuJoCo segmentation).",
        "",
        *speed,
        "",
        "Mesh distance-grid trade-off (all-mesh variant of the URDF, 640x480). False negatives: points "
        "within the margin of the meshes (exact open3d distance) that are kept, as a fraction of those; "
        "false positives: points beyond the margin that are removed, as a fraction of those. Grid node "
        "distances are never below the true distance, so errors mostly keep points rather than remove them.",
        "",
        *pitch,
    ]
    print("\n".join(lines))
    if args.write_docs:
        write_section(lines)


if __name__ == "__main__":
    main()
