"""Per-frame cost of filter-and-fill on simulated 640x480 and 1280x720 RGB-D frames, one core.

    python benchmarks/bench_filter_and_fill.py [--repeats 15]

Frames come from the MuJoCo tabletop (robot frame and human frame of the ``stack`` task). End to end, per
frame, in round-robin order within each repeat (so that load from other jobs hits all of them alike):

- floor: a plain NumPy unprojection of the same depth to base-frame points (pixel grids precomputed), the
  memory-bound minimum of any pipeline that reads the depth image;
- ours: ``filter_and_fill`` (fused unproject -> hand mask -> crop -> voxel means, then robot filter, fill);
- previous: the same stages unfused (``depth_to_points`` -> ``human_point_mask`` -> ``workspace_mask`` ->
  ``voxel_downsample`` -> ``robot_mask`` -> ``fill_gripper``), i.e. ``filter_and_fill`` before the fusion;
- Open3D: ``create_from_rgbd_image``, ``crop``, ``voxel_down_sample``, and
  ``RaycastingScene.compute_distance`` against the URDF's collision meshes posed by yourdfpy, plus NumPy for
  the mask and the fill.

Then ours stage by stage on the same inputs. Prints a Markdown table: median ms over the repeats, and the
median over repeats of the ratio to the floor of the same repeat.
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "osmesa")
os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")

import argparse  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402

import numpy as np  # noqa: E402
import open3d as o3d  # noqa: E402
import torch  # noqa: E402
import yourdfpy  # noqa: E402

from lerobot_lidea.dataset.contract import JOINT_NAMES, Embodiment  # noqa: E402
from lerobot_lidea.geometry import (  # noqa: E402
    FilterAndFillParams,
    GripperTemplate,
    RobotFilter,
    depth_to_points,
    dilate_mask,
    fill_gripper,
    filter_and_fill,
    hand_mask_from_array,
    human_point_mask,
    voxel_downsample,
    workspace_mask,
)
from lerobot_lidea.geometry.fill import robot_joint_vector  # noqa: E402
from lerobot_lidea.geometry.robot_model import default_urdf_path  # noqa: E402
from lerobot_lidea.geometry.voxel import DepthVoxels, depth_to_voxels  # noqa: E402
from lerobot_lidea.sim.camera import D415Config  # noqa: E402
from lerobot_lidea.sim.scene import SimConfig, TabletopSim  # noqa: E402
from lerobot_lidea.sim.tasks import make_task  # noqa: E402

torch.set_num_threads(1)
o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
PARAMS = FilterAndFillParams()
MARGIN = 0.01


def render(width: int, height: int) -> dict[Embodiment, dict]:
    sim = TabletopSim(make_task("stack"), SimConfig(camera=D415Config(width=width, height=height)))
    # The scene's offscreen framebuffer defaults to 640x480: grow it for larger cameras.
    sim.model.vis.global_.offwidth = max(sim.model.vis.global_.offwidth, width)
    sim.model.vis.global_.offheight = max(sim.model.vis.global_.offheight, height)
    frames = {}
    for embodiment in Embodiment:
        rng = np.random.default_rng(0)
        sim.reset(embodiment, rng)
        out = sim.render(rng=rng)
        frames[embodiment] = {
            "depth": out["depth"],
            "rgb": out["rgb"],
            "hand_mask": out["hand_mask"],
            "K": sim.camera.K,
            "T_base_cam": sim.camera.T_base_cam,
            "T_base_tcp": sim.agent_tcp_pose(),
            "gripper_width": float(np.clip(sim.agent_width(), 0, 0.085)),
            "joints": sim.joint_positions(),
        }
    sim.close()
    return frames


def timed(fns: dict[str, Callable[[], object]], repeats: int) -> dict[str, list[float]]:
    """Seconds per call of each function, called in turn within each repeat (after one warm-up call)."""
    for fn in fns.values():
        fn()
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            start = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - start)
    return times


class PlainUnprojection:
    """The floor: every valid pixel to a base-frame point, in textbook NumPy (pixel grids precomputed)."""

    def __init__(self, height: int, width: int):
        self.v, self.u = np.indices((height, width), dtype=np.float32)

    def __call__(self, frame: dict) -> np.ndarray:
        depth, K = frame["depth"], frame["K"].astype(np.float32)
        T = frame["T_base_cam"].astype(np.float32)
        valid = np.isfinite(depth) & (depth > 0)
        z = depth[valid]
        x = (self.u[valid] - K[0, 2]) * z / K[0, 0]
        y = (self.v[valid] - K[1, 2]) * z / K[1, 1]
        return np.stack([x, y, z], axis=1) @ T[:3, :3].T + T[:3, 3]


def ours(frame: dict, embodiment: Embodiment, robot_filter: RobotFilter, template: GripperTemplate, stride=1):
    return filter_and_fill(
        frame["depth"],
        frame["K"],
        frame["T_base_cam"],
        frame["T_base_tcp"],
        frame["gripper_width"],
        embodiment,
        rgb=frame["rgb"],
        joint_positions=frame["joints"],
        hand_mask=frame["hand_mask"],
        robot_filter=robot_filter,
        template=template,
        params=FilterAndFillParams(pixel_stride=stride),
    )


def previous(frame: dict, embodiment: Embodiment, robot_filter: RobotFilter, template: GripperTemplate):
    """filter_and_fill before the fusion: the same stages, each over the whole (N, 3) cloud."""
    points, colors, pixels = depth_to_points(
        frame["depth"], frame["K"], frame["T_base_cam"], frame["rgb"], return_pixel_indices=True
    )
    keep = workspace_mask(points, PARAMS.workspace_min, PARAMS.workspace_max)
    if embodiment is Embodiment.HUMAN:
        keep &= ~human_point_mask(pixels, frame["hand_mask"], frame["depth"].shape, PARAMS.hand_dilation_px)
    rows = np.flatnonzero(keep)
    points, colors = voxel_downsample(points.take(rows, axis=0), PARAMS.voxel_size, colors.take(rows, axis=0))
    if embodiment is Embodiment.ROBOT:
        q = robot_joint_vector(robot_filter, frame["joints"], frame["gripper_width"])
        rows = np.flatnonzero(~robot_filter.robot_mask(points, q))
        points, colors = points.take(rows, axis=0), colors.take(rows, axis=0)
    return fill_gripper(
        points, frame["T_base_tcp"], frame["gripper_width"], template, colors, PARAMS.gripper_color
    )


def stage_times(
    frames: dict, floor: PlainUnprojection, robot_filter: RobotFilter, template: GripperTemplate, repeats: int
) -> dict:
    """Our stages alone on the robot frame (the hand mask on the human frame), with the floor among them."""
    robot, human = frames[Embodiment.ROBOT], frames[Embodiment.HUMAN]

    def fused() -> DepthVoxels:
        return depth_to_voxels(
            robot["depth"],
            robot["K"],
            robot["T_base_cam"],
            PARAMS.workspace_min,
            PARAMS.workspace_max,
            PARAMS.voxel_size,
            rgb=robot["rgb"],
        )

    voxels = fused().points
    q = robot_joint_vector(robot_filter, robot["joints"], robot["gripper_width"])
    return timed(
        {
            "floor": lambda: floor(robot),
            "unproject only (depth_to_points, rgb)": lambda: depth_to_points(
                robot["depth"], robot["K"], robot["T_base_cam"], robot["rgb"]
            ),
            "fused unproject+crop+voxel (depth_to_voxels, rgb)": fused,
            "hand mask dilation": lambda: dilate_mask(
                hand_mask_from_array(human["hand_mask"]), PARAMS.hand_dilation_px
            ),
            f"robot filter ({len(voxels)} voxels)": lambda: robot_filter.robot_mask(voxels, q),
            "fill": lambda: fill_gripper(voxels, robot["T_base_tcp"], robot["gripper_width"], template),
        },
        repeats,
    )


class Open3DBaseline:
    """The same pipeline with Open3D's RGB-D cloud, crop, voxel grid and raycasting distance queries."""

    def __init__(self, template: GripperTemplate):
        self.urdf = yourdfpy.URDF.load(
            str(default_urdf_path()), build_collision_scene_graph=True, load_collision_meshes=True
        )
        self.template = template
        self.box = o3d.geometry.AxisAlignedBoundingBox(PARAMS.workspace_min, PARAMS.workspace_max)

    def unproject(self, frame: dict, depth: np.ndarray) -> o3d.geometry.PointCloud:
        height, width = depth.shape
        K = frame["K"]
        intrinsic = o3d.camera.PinholeCameraIntrinsic(width, height, K[0, 0], K[1, 1], K[0, 2], K[1, 2])
        rgbd = o3d.geometry.RGBDImage.create_from_color_and_depth(
            o3d.geometry.Image(np.ascontiguousarray(frame["rgb"])),
            o3d.geometry.Image(np.ascontiguousarray(depth)),
            depth_scale=1.0,
            depth_trunc=10.0,
            convert_rgb_to_intensity=False,
        )
        return o3d.geometry.PointCloud.create_from_rgbd_image(
            rgbd, intrinsic, np.linalg.inv(frame["T_base_cam"])
        )

    def robot_distance_scene(self, frame: dict) -> o3d.t.geometry.RaycastingScene:
        self.urdf.update_cfg(
            {
                **dict(zip(JOINT_NAMES, frame["joints"], strict=True)),
                "finger_joint": frame["gripper_width"] / 2,
            }
        )
        mesh = self.urdf.collision_scene.to_mesh()
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(
            o3d.core.Tensor(np.asarray(mesh.vertices, dtype=np.float32)),
            o3d.core.Tensor(np.asarray(mesh.faces, dtype=np.uint32)),
        )
        return scene

    def __call__(self, frame: dict, embodiment: Embodiment) -> np.ndarray:
        depth = frame["depth"]
        if embodiment is Embodiment.HUMAN:
            depth = np.where(self.dilated_mask(frame), 0.0, depth).astype(np.float32)
        cloud = self.unproject(frame, depth).crop(self.box).voxel_down_sample(PARAMS.voxel_size)
        points = np.asarray(cloud.points, dtype=np.float32)
        if embodiment is Embodiment.ROBOT:
            distance = self.robot_distance_scene(frame).compute_distance(o3d.core.Tensor(points)).numpy()
            points = points[distance > MARGIN]
        return fill_gripper(points, frame["T_base_tcp"], frame["gripper_width"], self.template)

    def dilated_mask(self, frame: dict) -> np.ndarray:
        import cv2

        size = 2 * PARAMS.hand_dilation_px + 1
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
        return cv2.dilate(frame["hand_mask"].astype(np.uint8), kernel).astype(bool)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    robot_filter = RobotFilter.from_urdf(default_urdf_path(), margin=MARGIN)
    template = GripperTemplate(spacing=PARAMS.voxel_size)
    baseline = Open3DBaseline(template)
    print("| frame | path | ms per frame (median) | x floor (median) |")
    print("|---|---|---:|---:|")
    for width, height in ((640, 480), (1280, 720)):
        frames = render(width, height)
        floor = PlainUnprojection(height, width)
        rows: dict[str, list[float]] = {}
        for embodiment, frame in frames.items():
            name = embodiment.name.lower()
            same = (
                ours(frame, embodiment, robot_filter, template),
                previous(frame, embodiment, robot_filter, template),
            )
            np.testing.assert_array_equal(same[0].points, same[1][0])  # the fusion changes no voxel
            np.testing.assert_array_equal(same[0].colors, same[1][1])
            fns = {
                f"floor: plain NumPy unprojection ({name} frame)": lambda frame=frame, floor=floor: floor(
                    frame
                ),
                f"ours: filter_and_fill ({name} frame)": lambda frame=frame, e=embodiment: ours(
                    frame, e, robot_filter, template
                ),
                f"ours, pixel_stride 2 ({name} frame)": lambda frame=frame, e=embodiment: ours(
                    frame, e, robot_filter, template, stride=2
                ),
                f"previous: unfused stages ({name} frame)": lambda frame=frame, e=embodiment: previous(
                    frame, e, robot_filter, template
                ),
                f"Open3D baseline ({name} frame)": lambda frame=frame, e=embodiment: baseline(frame, e),
            }
            rows.update(timed(fns, args.repeats))
        stages = stage_times(frames, floor, robot_filter, template, args.repeats)
        stage_floor = np.array(stages.pop("floor"))
        for name, times in {**rows, **{f"stage: {k}": v for k, v in stages.items()}}.items():
            own_floor = (
                np.array(rows[f"floor: plain NumPy unprojection ({name.rsplit('(', 1)[1]}"])
                if name.endswith(" frame)")
                else stage_floor
            )
            ratio = statistics.median(np.array(times) / own_floor)
            print(f"| {width}x{height} | {name} | {1e3 * statistics.median(times):.2f} | {ratio:.2f}x |")
        num_points = int(np.count_nonzero(frames[Embodiment.ROBOT]["depth"] > 0))
        print(f"| {width}x{height} | (valid pixels per frame) | {num_points} | |")


if __name__ == "__main__":
    main()
