"""The benchmark's cells: which data each trains on, which encoders and filters it uses, how it is evaluated.

Demo counts come from the config (``data.robot_demos_few`` = 10, ``data.robot_demos_all`` = 50,
``data.human_demos`` = 40 in the full preset; the names are the full preset's). Human frames always go through
E_H (the teacher); robot frames through ``robot_encoder``: E_H ("teacher", the undistilled encoder), E_P
("stage1") or E_R ("stage2").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from lerobot_lidea.utils.cli import UsageError

RobotData = Literal["none", "few", "all"]
HumanData = Literal["none", "in_distribution", "ood"]
RobotEncoder = Literal["teacher", "stage1", "stage2"]


@dataclass(frozen=True)
class Cell:
    name: str
    shows: str  # what the cell measures (the paper's figure / table)
    robot: RobotData
    human: HumanData
    robot_encoder: RobotEncoder
    filter_human: bool = True
    filter_robot: bool = True
    fill_gripper: bool = True
    eval_ood: bool = False
    # Another cell whose trained policy this one evaluates (same data, encoders and filters).
    trained_as: str | None = None
    fig5: str | None = None  # its series in the Fig. 5 plot, if any

    @property
    def train_id(self) -> str:
        return self.trained_as or self.name


ROBOT_ONLY, LIDEA = "robot only", "LIDEA (+ human demos)"
_LIDEA = {"robot": "few", "human": "in_distribution", "robot_encoder": "stage2"}

CELLS: tuple[Cell, ...] = (
    Cell(
        "robot_10", "Fig. 5: robot only, 20 % of the robot demos", "few", "none", "teacher", fig5=ROBOT_ONLY
    ),
    Cell(
        "robot_50", "Fig. 5: robot only, 100 % of the robot demos", "all", "none", "teacher", fig5=ROBOT_ONLY
    ),
    Cell("lidea_10r_40h", "Fig. 5: the claim, >= 0.9 x robot_50", **_LIDEA, fig5=LIDEA),
    Cell("no_filter_human", "Table IV: no human filter", **_LIDEA, filter_human=False),
    Cell("no_filter_robot", "Table IV: no robot filter", **_LIDEA, filter_robot=False),
    Cell(
        "no_filter_both",
        "Table IV: no filters, no fill",
        **_LIDEA,
        filter_human=False,
        filter_robot=False,
        fill_gripper=False,
    ),
    Cell(
        "no_distill", "Table III: one encoder (E_H) for both embodiments", "few", "in_distribution", "teacher"
    ),
    Cell("stage1_only", "Table III: E_P instead of E_R", "few", "in_distribution", "stage1"),
    Cell("human_only", "human demos alone", "none", "in_distribution", "stage2", fig5=LIDEA),
    Cell(
        "human_only_no_filter",
        "human demos alone without filter-and-fill (explicit 3D alignment off)",
        "none",
        "in_distribution",
        "stage2",
        filter_human=False,
        filter_robot=False,
        fill_gripper=False,
    ),
    Cell(
        "human_only_no_distill",
        "human demos alone, E_H for the robot frames too (implicit 2D alignment off)",
        "none",
        "in_distribution",
        "teacher",
    ),
    Cell(
        "ood_robot_only",
        "Table II: robot only, OOD evaluation",
        "few",
        "none",
        "teacher",
        eval_ood=True,
        trained_as="robot_10",
    ),
    Cell("ood_lidea", "Table II: + OOD human demos, OOD evaluation", "few", "ood", "stage2", eval_ood=True),
)
CELL_NAMES = tuple(cell.name for cell in CELLS)
BY_NAME = {cell.name: cell for cell in CELLS}


def select_cells(names: str) -> list[Cell]:
    """The cells named in a comma-separated list, in the benchmark's order (empty = all); a UsageError naming
    ``--cells`` for unknown names."""
    wanted = [name.strip() for name in names.split(",") if name.strip()]
    unknown = [name for name in wanted if name not in BY_NAME]
    if unknown:
        raise UsageError(f"--cells: unknown cell(s) {', '.join(unknown)}; known: {', '.join(CELL_NAMES)}")
    return [cell for cell in CELLS if not wanted or cell.name in wanted]
