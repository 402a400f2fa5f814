"""Options of ``lidea-synthesize-pseudo`` (pseudo-robot pair synthesis, stages 1 and 2)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from lerobot_lidea.convert.config import ConvertConfig
from lerobot_lidea.convert.inpaint import InpainterConfig, OpenCVInpainterConfig
from lerobot_lidea.convert.placement import PlacementConfig
from lerobot_lidea.utils.flags import check_min, check_positive


@dataclass
class RobotModelConfig:
    # Robot description rendered as the pseudo-robot: the repo's Rizon 4 + 2F-85 by default, or the official
    # URDF with meshes (flexiv_description + robotiq_description), whose package:// paths are resolved with
    # package_dirs ({package name: folder}) or by searching the folders above the URDF.
    urdf: Path | None = None
    package_dirs: dict[str, Path] = field(default_factory=dict)


@dataclass
class SynthesizeConfig(ConvertConfig):
    """Stage 1: human demos (``lidea-convert`` output) -> HPP paired sequences at ``--root``.
    Stage 2: robot demos (contract, with joints) -> the stage-2 pair LeRobotDataset at ``--root``."""

    stage: int = 1
    # Repo id of the input LeRobotDataset at --src (any label when it is local).
    src_repo_id: str = "local/lidea_demos"
    image_height: int = 288  # stage-2 output size (stage 1 keeps the input size)
    image_width: int = 512
    robot: RobotModelConfig = field(default_factory=RobotModelConfig)
    inpainter: InpainterConfig = field(default_factory=OpenCVInpainterConfig)
    placement: PlacementConfig = field(default_factory=PlacementConfig)
    # Temporal smoothing (Gaussian sigma, frames) of the gripper fitted to the hand.
    smoothing: float = 1.0
    # Frames whose gripper pose the arm cannot reach within these errors are skipped.
    ik_position_tolerance_m: float = 0.01
    ik_rotation_tolerance_rad: float = 0.1
    # Let scene surfaces in front of the robot (from the depth map) hide it.
    depth_occlusion: bool = True

    def check_options(self) -> None:
        super().check_options()
        if self.stage not in (1, 2):
            raise ValueError(f"--stage must be 1 or 2, got {self.stage}")
        check_min(self.smoothing, "--smoothing", 0, integer=False)
        check_positive(self.ik_position_tolerance_m, "--ik_position_tolerance_m")
        check_positive(self.ik_rotation_tolerance_rad, "--ik_rotation_tolerance_rad")

    def validate(self) -> None:
        super().validate()
        if self.stage == 1 and self.root is None:
            raise ValueError("--root=<output HPP directory> is required for --stage=1")
