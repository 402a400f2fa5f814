"""``lidea-demo``: the README's main job — the whole LIDEA pipeline on a simulated default.

    lidea-demo [--output_dir=outputs/demo] [--pipeline.task=stack] [--pipeline.train_steps=300] [--rerun=true]
    lidea-demo --frames_only=true     # only the filter-and-fill frames (about a minute)

The pipeline (``lerobot_lidea.cli.pipeline``) runs simulated demos → validation → ``lerobot-train`` (robot
only and robot + human) → ``lerobot-eval`` → report. Its first stage is the filter-and-fill picture made here:

1. ``render_frames``: the MuJoCo tabletop (``lerobot_lidea.sim``: the Rizon 4 + 2F-85 from the project URDF, a
   table, the simulated D415, and a kinematic human hand of capsules along a 21-keypoint skeleton) rendered
   once with the robot and once with the hand: RGB, depth (m), hand mask, camera, TCP/gripper width, joints.
2. ``align_frames``: the raw cloud (unproject + workspace crop + voxel grid) and the hybrid cloud
   (``filter_and_fill``: robot removed by forward kinematics / hand removed by its mask, virtual gripper
   filled at the TCP), with the point count of every stage.
3. ``plot_clouds``: one PNG, per embodiment the RGB image with the hand mask, the raw and the hybrid cloud;
   with ``--rerun=true`` also a rerun recording (.rrd).
"""

import logging
import os
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import matplotlib
import numpy as np
from lerobot.configs import parser

from lerobot_lidea.cli.pipeline import Pipeline, PipelineConfig
from lerobot_lidea.dataset.contract import Embodiment
from lerobot_lidea.geometry import (
    FilterAndFillParams,
    GripperTemplate,
    HybridCloud,
    RobotFilter,
    filter_and_fill,
)
from lerobot_lidea.geometry.robot_model import default_urdf_path
from lerobot_lidea.sim.camera import D415Config
from lerobot_lidea.sim.scene import SimConfig, TabletopSim
from lerobot_lidea.sim.tasks import make_task
from lerobot_lidea.utils.cli import command
from lerobot_lidea.utils.flags import check_min, check_positive

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

logger = logging.getLogger(__name__)

GRIPPER_PLOT_COLOR = (1.0, 0.1, 0.9)
HAND_MASK_PLOT_COLOR = (0.0, 0.9, 1.0)
MAX_PLOTTED_POINTS = 25000


@dataclass
class DemoConfig:
    output_dir: str = "outputs/demo"
    task: str = "stack"
    seed: int = 0
    camera: D415Config = field(default_factory=D415Config)
    voxel_size: float = 0.005
    robot_margin: float = 0.01
    hand_dilation_px: int = 5
    rerun: bool = False  # also write a rerun recording (needs rerun-sdk, the "viz" extra)
    frames_only: bool = False  # only the filter-and-fill frames, not the whole pipeline
    pipeline: PipelineConfig = field(default_factory=PipelineConfig)

    def __post_init__(self) -> None:
        make_task(self.task)  # validates the name
        check_min(self.seed, "--seed", 0)
        check_min(self.hand_dilation_px, "--hand_dilation_px", 0)
        check_positive(self.voxel_size, "--voxel_size")
        check_min(self.robot_margin, "--robot_margin", 0, integer=False)


@dataclass
class DemoFrame:
    """One rendered RGB-D observation and the agent state that goes with it (robot base frame)."""

    embodiment: Embodiment
    rgb: np.ndarray
    depth_m: np.ndarray
    hand_mask: np.ndarray
    K: np.ndarray
    T_base_cam: np.ndarray
    T_base_tcp: np.ndarray
    width: float
    joints: np.ndarray


def render_frames(cfg: DemoConfig) -> list[DemoFrame]:
    """Stage 1: one robot frame and one human frame of the same task scene."""
    sim = TabletopSim(make_task(cfg.task), SimConfig(camera=cfg.camera))
    frames = []
    try:
        for embodiment in (Embodiment.ROBOT, Embodiment.HUMAN):
            rng = np.random.default_rng(cfg.seed)
            sim.reset(embodiment, rng)
            rendered = sim.render(rng=rng)
            frames.append(
                DemoFrame(
                    embodiment=embodiment,
                    rgb=rendered["rgb"],
                    depth_m=rendered["depth"],
                    hand_mask=rendered["hand_mask"],
                    K=sim.camera.K,
                    T_base_cam=sim.camera.T_base_cam,
                    T_base_tcp=sim.agent_tcp_pose(),
                    width=float(np.clip(sim.agent_width(), 0.0, 0.085)),
                    joints=sim.joint_positions(),
                )
            )
    finally:
        sim.close()
    return frames


def align_frames(frames: list[DemoFrame], cfg: DemoConfig) -> list[tuple[HybridCloud, HybridCloud]]:
    """Stage 2: (raw cloud, hybrid cloud) per frame."""
    params = FilterAndFillParams(voxel_size=cfg.voxel_size, hand_dilation_px=cfg.hand_dilation_px)
    raw_params = FilterAndFillParams(
        voxel_size=cfg.voxel_size, filter_robot=False, filter_human=False, fill=False
    )
    robot_filter = RobotFilter.from_urdf(default_urdf_path(), margin=cfg.robot_margin)
    template = GripperTemplate(spacing=cfg.voxel_size)
    clouds = []
    for frame in frames:
        inputs = {
            "depth": frame.depth_m,
            "K": frame.K,
            "T_base_cam": frame.T_base_cam,
            "T_base_tcp": frame.T_base_tcp,
            "width": frame.width,
            "embodiment": frame.embodiment,
            "rgb": frame.rgb,
            "joint_positions": frame.joints,
            "hand_mask": frame.hand_mask,
            "robot_filter": robot_filter,
            "template": template,
        }
        clouds.append(
            (filter_and_fill(**inputs, params=raw_params), filter_and_fill(**inputs, params=params))
        )
    return clouds


def _scatter(ax, cloud: HybridCloud, title: str, rng: np.random.Generator) -> None:
    rows = np.arange(len(cloud.points))
    if len(rows) > MAX_PLOTTED_POINTS:
        rows = np.sort(rng.choice(rows, MAX_PLOTTED_POINTS, replace=False))
    colors = cloud.colors[rows].copy()
    colors[cloud.is_gripper[rows]] = GRIPPER_PLOT_COLOR
    points = cloud.points[rows]
    ax.scatter(points[:, 0], points[:, 1], points[:, 2], c=colors, s=0.3, linewidths=0, depthshade=False)
    ax.set_box_aspect(np.ptp(points, axis=0) + 1e-3)
    ax.view_init(elev=35, azim=-150)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("x (m)", fontsize=7)
    ax.set_ylabel("y (m)", fontsize=7)
    ax.tick_params(labelsize=6)


def plot_clouds(frames: list[DemoFrame], clouds: list[tuple[HybridCloud, HybridCloud]], path: Path) -> None:
    """Stage 3: RGB (+ hand mask), raw cloud and hybrid cloud of every frame in one PNG."""
    rng = np.random.default_rng(0)
    figure = plt.figure(figsize=(15, 5 * len(frames)))
    for row, (frame, (raw, hybrid)) in enumerate(zip(frames, clouds, strict=True)):
        name = frame.embodiment.name.lower()
        image_ax = figure.add_subplot(len(frames), 3, 3 * row + 1)
        overlay = frame.rgb.astype(np.float32) / 255
        overlay[frame.hand_mask] = 0.4 * overlay[frame.hand_mask] + 0.6 * np.array(HAND_MASK_PLOT_COLOR)
        image_ax.imshow(overlay)
        image_ax.set_title(f"{name} frame (hand mask in cyan)", fontsize=9)
        image_ax.axis("off")
        _scatter(
            figure.add_subplot(len(frames), 3, 3 * row + 2, projection="3d"),
            raw,
            f"{name}: raw cloud ({len(raw.points)} voxels)",
            rng,
        )
        _scatter(
            figure.add_subplot(len(frames), 3, 3 * row + 3, projection="3d"),
            hybrid,
            f"{name}: hybrid cloud ({len(hybrid.points)} points, virtual gripper in magenta)",
            rng,
        )
    figure.tight_layout()
    _save_atomically(path, lambda tmp: figure.savefig(tmp, dpi=110, format="png"))
    plt.close(figure)


def write_rerun(frames: list[DemoFrame], clouds: list[tuple[HybridCloud, HybridCloud]], path: Path) -> None:
    import rerun as rr

    rr.init("lidea_demo")
    for frame, (raw, hybrid) in zip(frames, clouds, strict=True):
        name = frame.embodiment.name.lower()
        rr.log(f"{name}/image", rr.Image(frame.rgb))
        rr.log(f"{name}/raw", rr.Points3D(raw.points, colors=raw.colors))
        hybrid_colors = hybrid.colors.copy()
        hybrid_colors[hybrid.is_gripper] = GRIPPER_PLOT_COLOR
        rr.log(f"{name}/hybrid", rr.Points3D(hybrid.points, colors=hybrid_colors))
    _save_atomically(path, rr.save)


def _save_atomically(path: Path, write) -> None:
    """``write(tmp_path)`` then rename, so a half-written file never carries the final name."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}-", suffix=path.suffix)
    os.close(handle)
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def run_demo(cfg: DemoConfig) -> dict[str, Path]:
    """Run every stage; returns the written files by kind."""
    output_dir = Path(cfg.output_dir)
    frames = render_frames(cfg)
    clouds = align_frames(frames, cfg)
    for frame, (_, hybrid) in zip(frames, clouds, strict=True):
        counts = ", ".join(f"{stage} {count}" for stage, count in hybrid.stage_counts.items())
        print(f"{frame.embodiment.name.lower():>5} frame: {counts} (gripper {int(hybrid.is_gripper.sum())})")
    outputs = {"png": output_dir / "filter_and_fill.png"}
    plot_clouds(frames, clouds, outputs["png"])
    if cfg.rerun:
        outputs["rrd"] = output_dir / "filter_and_fill.rrd"
        write_rerun(frames, clouds, outputs["rrd"])
    for kind, path in outputs.items():
        print(f"wrote {kind}: {path}")
    return outputs


@command("lidea-demo")
@parser.wrap()
def main(cfg: DemoConfig) -> None:
    logging.basicConfig(level=logging.INFO)
    if cfg.frames_only:
        run_demo(cfg)
        return
    pipeline = Pipeline(
        cfg.pipeline,
        Path(cfg.output_dir),
        run_frames=lambda out: run_demo(replace(cfg, output_dir=str(out), task=cfg.pipeline.task)),
    )
    report = pipeline.run()
    print(f"outputs: {Path(cfg.output_dir).resolve()}")
    print(f"report:  {report.resolve()}")


if __name__ == "__main__":
    main()
