"""Where a trained policy closes its gripper in ``lidea_tabletop``, relative to the object it should grasp.

Rolls a checkpoint out through LeRobot's own ``rollout`` (the loop ``lerobot-eval`` runs, with the
checkpoint's saved processors) and records, at the first step the measured gripper width falls below
``--closing_width_m``: the TCP's horizontal offset from the graspable body's centre (and from the nearest
other task body), its height above that centre and the yaw error between the jaws and the body (boxes:
modulo 90°). Per episode also: the closest horizontal approach, how many width commands lay between open
and shut (a chunk unsure of the grasp's timing), whether the body was picked. These say whether a policy
fails by localisation, orientation or timing.

    python benchmarks/diagnose_grasps.py --policy_path=OUT/checkpoints/last/pretrained_model --task=stack \
        --seed=5000 --episodes=10 --image_width=128 --image_height=96

Use development seeds, never the evaluation seeds a result is reported on.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
from pathlib import Path

import numpy as np
import torch
from lerobot.configs.policies import PreTrainedConfig
from lerobot.envs.factory import make_env, make_env_pre_post_processors
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot.scripts.lerobot_eval import rollout

from lerobot_lidea.policy.configuration_lidea import ENSEMBLE_MODES
from lerobot_lidea.sim.env_config import LideaTabletopEnvConfig
from lerobot_lidea.sim.tasks.base import body_yaw

OPEN_COMMAND_M, SHUT_COMMAND_M = 0.075, 0.01
# A lift the task counts (stack: 2 cm), and a release whose body centre is this far above the other's (on it).
LIFTED_M, ON_TOP_DZ_M = 0.02, 0.02


def box_yaw_error(gripper_yaw: float, body_yaw_rad: float) -> float:
    """Smallest angle (rad) between the jaws' yaw and a box's yaw, modulo the box's 90° symmetry."""
    error = (gripper_yaw - body_yaw_rad) % (np.pi / 2)
    return float(min(error, np.pi / 2 - error))


def snapshot(tabletop, target: str, others: list[str]) -> dict:
    """The sim's state after a step: TCP, jaw yaw, measured width, the target body and the other bodies."""
    sim = tabletop.sim
    T_base_tcp = sim.tcp_pose()
    return {
        "tcp": T_base_tcp[:3, 3].copy(),
        "gripper_yaw": float(np.arctan2(T_base_tcp[1, 1], T_base_tcp[0, 1])),
        "width": sim.gripper_width(),
        "body": sim.data.xpos[sim.body_id(target)].copy(),
        "body_yaw": body_yaw(sim, target),
        "others": [sim.data.xpos[sim.body_id(name)].copy() for name in others],
        "grasping": sim.is_grasping(target),
    }


def horizontal(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm((a - b)[:2]))


def grasp_row(trace: list[dict], commanded_width: np.ndarray, closing_width_m: float) -> dict:
    """One episode's figures (metres, degrees) from its per-step snapshots and width commands."""
    row = {
        "picked": any(t["grasping"] for t in trace),
        "min_xy_m": min(horizontal(t["tcp"], t["body"]) for t in trace),
        "partial_commands": int(
            ((commanded_width > SHUT_COMMAND_M) & (commanded_width < OPEN_COMMAND_M)).sum()
        ),
    }
    step = next((i for i, t in enumerate(trace) if t["width"] < closing_width_m), None)
    if step is not None:
        at = trace[step]
        row |= {
            "step": step,
            "xy_m": horizontal(at["tcp"], at["body"]),
            "other_xy_m": min((horizontal(at["tcp"], p) for p in at["others"]), default=float("nan")),
            "dz_m": float(at["tcp"][2] - at["body"][2]),
            "yaw_deg": float(np.degrees(box_yaw_error(at["gripper_yaw"], at["body_yaw"]))),
        }
    grasped = next((i for i, t in enumerate(trace) if t["grasping"]), None)
    released = (
        None
        if grasped is None
        else next((i for i in range(grasped, len(trace)) if trace[i]["width"] > closing_width_m), None)
    )
    if grasped is not None:  # the carry: how high the body was lifted, how near the other bodies it came
        carry = trace[grasped : released if released is not None else len(trace)] or [trace[grasped]]
        row |= {
            "lift_m": float(max(t["body"][2] for t in carry) - trace[0]["body"][2]),  # above its start
            "carry_closest_xy_m": min(
                (horizontal(t["body"], p) for t in carry for p in t["others"]), default=float("nan")
            ),
        }
    if released is not None:  # where the gripper reopened after a pick: the body vs the nearest other body
        at = trace[released]
        nearest = min(at["others"], key=lambda p: horizontal(at["body"], p), default=None)
        if nearest is not None:
            row |= {
                "release_step": released,
                "release_xy_m": horizontal(at["body"], nearest),
                "release_dz_m": float(at["body"][2] - nearest[2]),
            }
    return row


def describe(row: dict) -> str:
    closed = (
        f"closes at step {row['step']:3d}: xy {row['xy_m'] * 100:5.1f} cm (other body "
        f"{row['other_xy_m'] * 100:5.1f} cm), dz {row['dz_m'] * 100:5.1f} cm, yaw {row['yaw_deg']:4.1f} deg"
        if "step" in row
        else "never closes"
    )
    if "lift_m" in row:
        closed += (
            f"; lifts it {row['lift_m'] * 100:4.1f} cm, carries it to "
            f"{row['carry_closest_xy_m'] * 100:4.1f} cm of the other body"
        )
    if "release_step" in row:
        closed += (
            f"; reopens at step {row['release_step']}: {row['release_xy_m'] * 100:5.1f} cm beside the other "
            f"body, {row['release_dz_m'] * 100:5.1f} cm above it"
        )
    return (
        f"seed {row['seed']}: {closed}; closest xy {row['min_xy_m'] * 100:5.1f} cm; "
        f"partial width commands {row['partial_commands']}; picked {row['picked']}; success {row['success']}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--policy_path", type=Path, required=True)
    parser.add_argument("--task", default="stack")
    parser.add_argument("--seed", type=int, default=5000)
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--image_width", type=int, default=128)
    parser.add_argument("--image_height", type=int, default=96)
    parser.add_argument("--closing_width_m", type=float, default=0.07)
    parser.add_argument("--n_action_steps", type=int, default=None, help="override the checkpoint's")
    parser.add_argument(
        "--temporal_ensemble_mode", default=None, choices=ENSEMBLE_MODES, help="override the checkpoint's"
    )
    parser.add_argument(
        "--gripper_command_widths", type=float, nargs=2, default=None, help="(shut, open) m: a binary gripper"
    )
    args = parser.parse_args()
    if not (args.policy_path / "config.json").is_file():
        parser.error(f"--policy_path: {args.policy_path} has no config.json (not a saved policy)")

    policy_cfg = PreTrainedConfig.from_pretrained(args.policy_path)
    policy_cfg.pretrained_path = str(args.policy_path)
    policy_cfg.device = "cpu"
    overrides = {
        "n_action_steps": args.n_action_steps,
        "temporal_ensemble_mode": args.temporal_ensemble_mode,
        "gripper_command_widths": args.gripper_command_widths and tuple(args.gripper_command_widths),
    }
    try:  # through the config's own checks
        policy_cfg = dataclasses.replace(policy_cfg, **{k: v for k, v in overrides.items() if v is not None})
    except ValueError as error:
        parser.error(f"an override of {args.policy_path}/config.json: {error}")
    env_cfg = LideaTabletopEnvConfig(
        task=args.task, observation_width=args.image_width, observation_height=args.image_height
    )
    env = next(iter(next(iter(make_env(env_cfg, n_envs=1).values())).values()))
    policy = make_policy(cfg=policy_cfg, env_cfg=env_cfg)
    policy.eval()
    preprocessor, postprocessor = make_pre_post_processors(
        policy_cfg=policy_cfg,
        pretrained_path=str(args.policy_path),
        preprocessor_overrides={"device_processor": {"device": "cpu"}},
    )
    env_preprocessor, env_postprocessor = make_env_pre_post_processors(env_cfg=env_cfg, policy_cfg=policy_cfg)
    tabletop = env.envs[0].unwrapped
    target = tabletop.sim.task.graspable_bodies[0]
    others = [name for name in tabletop.sim.task.interaction_bodies if name != target]

    rows = []
    for seed in range(args.seed, args.seed + args.episodes):
        trace: list[dict] = []
        with torch.no_grad():
            result = rollout(
                env,
                policy,
                env_preprocessor,
                env_postprocessor,
                preprocessor,
                postprocessor,
                seeds=[seed],
                render_callback=lambda _env, trace=trace: trace.append(snapshot(tabletop, target, others)),
            )
        row = {"seed": seed, "success": bool(result["success"].any())}
        # LeRobot's vector env resets a finished episode inside its last step (AutoresetMode.SAME_STEP), so
        # the last snapshot is the next episode's first scene: drop it.
        row |= grasp_row(trace[:-1], result["action"][0, :, -1].numpy(), args.closing_width_m)
        rows.append(row)
        print(describe(row), flush=True)

    closed = [r for r in rows if "step" in r]
    picked, succeeded = sum(r["picked"] for r in rows), sum(r["success"] for r in rows)
    lifted = sum(r.get("lift_m", 0.0) >= LIFTED_M for r in rows)
    on_top = sum(r.get("release_dz_m", 0.0) >= ON_TOP_DZ_M for r in rows)
    print(
        f"\n{len(rows)} episodes: closed {len(closed)}, picked {picked}, lifted >= {LIFTED_M * 100:.0f} cm "
        f"{lifted}, released over the other body {on_top}, success {succeeded}"
    )
    for key, scale, unit in (
        ("xy_m", 100, "cm"),
        ("other_xy_m", 100, "cm"),
        ("dz_m", 100, "cm"),
        ("yaw_deg", 1, "deg"),
    ):
        if closed:
            print(f"median {key} at closing: {statistics.median(r[key] for r in closed) * scale:.1f} {unit}")
    released = [r for r in rows if "release_step" in r]
    if released:
        print(
            f"released after a pick: {len(released)}; median xy from the other body "
            f"{statistics.median(r['release_xy_m'] for r in released) * 100:.1f} cm, height above it "
            f"{statistics.median(r['release_dz_m'] for r in released) * 100:.1f} cm"
        )
    carried = [r for r in rows if "lift_m" in r]
    if carried:
        lift = statistics.median(r["lift_m"] for r in carried)
        closest = statistics.median(r["carry_closest_xy_m"] for r in carried)
        print(f"picked: median lift {lift * 100:.1f} cm, closest to the other body {closest * 100:.1f} cm")
    print(f"median closest xy: {statistics.median(r['min_xy_m'] for r in rows) * 100:.1f} cm")
    print(f"median partial width commands: {statistics.median(r['partial_commands'] for r in rows)}")


if __name__ == "__main__":
    main()
