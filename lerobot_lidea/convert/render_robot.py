"""Offscreen rendering of the robot at given joints through a real camera (MuJoCo), and compositing.

The robot comes from a URDF: the repo's Rizon 4 + 2F-85 (primitive shapes) by default, or the official
description with meshes when the user points to it (``package://<pkg>/...`` mesh paths are resolved through
``package_dirs`` or by searching the folders above the URDF). The camera follows the data's pinhole ``K`` and
``T_base_cam`` exactly (MuJoCo pixel intrinsics, as in ``lerobot_lidea.sim.camera``). Only visual geoms are
drawn. The MuJoCo model and the gripper's width -> joints mapping come from
:mod:`lerobot_lidea.geometry.robot_model`.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from lerobot_lidea.geometry.camera import PinholeCamera, add_camera_to_spec, mujoco_camera_quat
from lerobot_lidea.geometry.robot_model import robot_model, urdf_mjspec

CAMERA_NAME = "data_camera"
VISUAL_GROUP = 1  # MuJoCo's URDF import puts <visual> geoms in group 1 (contype 0), <collision> in group 0


@dataclass
class RobotRender:
    rgb: np.ndarray  # (H, W, 3) uint8
    mask: np.ndarray  # (H, W) bool, robot pixels
    depth_m: np.ndarray  # (H, W) float32, z-depth of the robot, 0 elsewhere


class RobotRenderer:
    """Renders the robot of a URDF into a pinhole camera; one compiled MuJoCo model per image size and K."""

    def __init__(self, urdf_path: Path | None = None, package_dirs: dict[str, Path] | None = None):
        self.robot = robot_model(urdf_path)
        self.package_dirs = {k: Path(v) for k, v in (package_dirs or {}).items()}
        self._models: dict[tuple, tuple[mujoco.MjModel, mujoco.MjData, mujoco.Renderer]] = {}
        # Free the GL contexts before interpreter teardown (MuJoCo's own __del__ fails that late).
        self._finalizer = weakref.finalize(self, _close_renderers, self._models)

    def _model(self, K: np.ndarray, height: int, width: int):
        key = (height, width, *np.round(np.asarray(K, dtype=float).reshape(-1), 6))
        if key not in self._models:
            spec = urdf_mjspec(self.robot.urdf_path, visual=True, package_dirs=self.package_dirs)
            spec.visual.global_.offwidth = max(width, 1)
            spec.visual.global_.offheight = max(height, 1)
            spec.worldbody.add_light(pos=[0.0, 0.0, 3.0], dir=[0.0, 0.0, -1.0], diffuse=[0.7, 0.7, 0.7])
            add_camera_to_spec(
                spec, PinholeCamera(np.asarray(K, float), np.eye(4), width, height), CAMERA_NAME
            )
            model = spec.compile()
            self._models[key] = (model, mujoco.MjData(model), mujoco.Renderer(model, height, width))
        return self._models[key]

    def render(
        self,
        joints: np.ndarray,
        gripper_width_m: float,
        K: np.ndarray,
        T_base_cam: np.ndarray,
        height: int,
        width: int,
    ) -> RobotRender:
        """The robot at ``joints`` (7,) rad and ``gripper_width_m``, seen by the camera (K, T_base_cam)."""
        model, data, renderer = self._model(K, height, width)
        camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA_NAME)
        model.cam_pos[camera_id] = np.asarray(T_base_cam)[:3, 3]
        model.cam_quat[camera_id] = mujoco_camera_quat(T_base_cam)
        self.robot.pose(model, data, joints, gripper_width_m)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_camlight(model, data)
        option = mujoco.MjvOption()
        option.geomgroup[:] = 0
        option.geomgroup[VISUAL_GROUP] = 1
        renderer.update_scene(data, camera=camera_id, scene_option=option)
        rgb = renderer.render().copy()
        renderer.enable_segmentation_rendering()
        renderer.update_scene(data, camera=camera_id, scene_option=option)
        segmentation = renderer.render()
        renderer.disable_segmentation_rendering()
        mask = segmentation[..., 0] >= 0
        renderer.enable_depth_rendering()
        renderer.update_scene(data, camera=camera_id, scene_option=option)
        depth = renderer.render().astype(np.float32)
        renderer.disable_depth_rendering()
        return RobotRender(rgb, mask, np.where(mask, depth, 0.0).astype(np.float32))

    def close(self) -> None:
        self._finalizer()


def _close_renderers(models: dict) -> None:
    for _, _, renderer in models.values():
        renderer.close()
    models.clear()


def composite(
    background_rgb: np.ndarray,
    render: RobotRender,
    scene_depth_m: np.ndarray | None = None,
    removed_mask: np.ndarray | None = None,
    depth_tolerance_m: float = 0.02,
) -> tuple[np.ndarray, np.ndarray]:
    """Paste the rendered robot over the background; returns (image, visible robot mask).

    With ``scene_depth_m``, scene surfaces closer to the camera than the robot (by ``depth_tolerance_m``)
    hide it, except inside ``removed_mask`` (the pixels of the removed human, whose depth is stale).
    """
    visible = render.mask.copy()
    if scene_depth_m is not None:
        occluding = (scene_depth_m > 0) & (scene_depth_m < render.depth_m - depth_tolerance_m)
        if removed_mask is not None:
            occluding &= ~removed_mask
        visible &= ~occluding
    image = background_rgb.copy()
    image[visible] = render.rgb[visible]
    return image, visible
