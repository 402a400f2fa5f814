"""benchmarks/diagnose_grasps.py: the per-episode grasp figures from a synthetic trace (no simulator)."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "diagnose_grasps.py"


@pytest.fixture(scope="module")
def diagnose():
    spec = importlib.util.spec_from_file_location("diagnose_grasps", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def snapshot(tcp, width, grasping=False, gripper_yaw=0.0, body=(0.5, 0.0, 0.0225), other=(0.6, 0.1, 0.03)):
    return {
        "tcp": np.array(tcp, dtype=float),
        "gripper_yaw": gripper_yaw,
        "width": width,
        "body": np.array(body, dtype=float),
        "body_yaw": math.radians(10.0),
        "others": [np.array(other, dtype=float)],
        "grasping": grasping,
    }


def test_box_yaw_error_is_modulo_a_quarter_turn(diagnose):
    assert diagnose.box_yaw_error(math.radians(95.0), math.radians(10.0)) == pytest.approx(math.radians(5.0))
    assert diagnose.box_yaw_error(math.radians(-40.0), math.radians(40.0)) == pytest.approx(
        math.radians(10.0)
    )


def test_grasp_row_reads_closing_and_reopening(diagnose):
    trace = [
        snapshot((0.50, 0.10, 0.20), 0.085),
        snapshot((0.52, 0.00, 0.03), 0.085),  # closest: 2 cm beside the block
        snapshot((0.53, 0.04, 0.025), 0.050, gripper_yaw=math.radians(40.0)),  # closes here
        snapshot((0.50, 0.00, 0.10), 0.045, grasping=True, body=(0.5, 0.0, 0.08)),
        snapshot((0.60, 0.10, 0.10), 0.085, body=(0.61, 0.1, 0.09)),  # reopens over the other body
    ]
    commanded = np.array([0.085, 0.085, 0.04, 0.0, 0.085])
    row = diagnose.grasp_row(trace, commanded, closing_width_m=0.07)
    assert row["picked"] and row["step"] == 2 and row["release_step"] == 4
    assert row["xy_m"] == pytest.approx(0.05)
    assert row["dz_m"] == pytest.approx(0.0025)
    assert row["yaw_deg"] == pytest.approx(30.0)
    assert row["min_xy_m"] == pytest.approx(0.0)  # the last two snapshots hold the TCP over the body
    assert row["partial_commands"] == 1
    assert row["release_xy_m"] == pytest.approx(0.01) and row["release_dz_m"] == pytest.approx(0.06)
    assert row["lift_m"] == pytest.approx(0.0575)  # 2.25 cm on the table → 8 cm while grasped
    assert row["carry_closest_xy_m"] == pytest.approx(math.hypot(0.1, 0.1))


def test_grasp_row_without_closing(diagnose):
    trace = [snapshot((0.5, 0.1, 0.2), 0.085), snapshot((0.5, 0.05, 0.1), 0.085)]
    row = diagnose.grasp_row(trace, np.array([0.085, 0.085]), closing_width_m=0.07)
    assert not row["picked"] and "step" not in row and "release_step" not in row
    assert row["min_xy_m"] == pytest.approx(0.05)


def test_grasp_row_when_the_gripper_reopens_as_it_grasps(diagnose):
    trace = [
        snapshot((0.52, 0.00, 0.03), 0.085),
        snapshot((0.50, 0.00, 0.03), 0.080, grasping=True),  # touches the block, still open wider than 7 cm
        snapshot((0.50, 0.00, 0.03), 0.085),
    ]
    row = diagnose.grasp_row(trace, np.array([0.085, 0.0, 0.085]), closing_width_m=0.07)
    assert row["picked"] and row["release_step"] == 1 and row["lift_m"] == pytest.approx(0.0)
    assert row["carry_closest_xy_m"] == pytest.approx(math.hypot(0.1, 0.1))


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--gripper_command_widths", "0.085", "0.0"], "`gripper_command_widths` must be None or"),
        (["--n_action_steps", "0"], "`n_action_steps` must be in"),
    ],
)
def test_overrides_go_through_the_config_checks(diagnose, tmp_path, monkeypatch, capsys, flags, message):
    from lerobot_lidea.policy.configuration_lidea import LideaConfig

    LideaConfig().save_pretrained(tmp_path)
    argv = ["diagnose_grasps.py", f"--policy_path={tmp_path}", "--task=stack", *flags]
    monkeypatch.setattr("sys.argv", argv)
    with pytest.raises(SystemExit):
        diagnose.main()
    assert message in capsys.readouterr().err
