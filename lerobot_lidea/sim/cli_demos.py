"""``lidea-sim-demos``: scripted demonstrations in the MuJoCo tabletop, written as a contract LeRobotDataset.

    lidea-sim-demos --task=stack --embodiment=robot --num_episodes=50 --repo_id=local/stack_robot \\
        --root=data/stack_robot [--seed=0] [--ood=false] [--num_workers=2] [--image_width=640
        --image_height=480]

Robot demos carry joints, the measured TCP (state) and the commanded TCP targets (action). Human demos carry
the hand keypoints, the hand masks and the virtual gripper fitted to the keypoints (``fit_gripper_to_hand``):
state = the fit at frame t, action = the fit at frame t+1. Failed episodes are dropped unless
``--keep_failed=true``. ``--render=false`` runs the experts without rendering or writing anything and only
reports the per-stage success (the evaluation behind docs/sim.md). Episode i uses seed ``seed + i``.
"""

import logging
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lerobot.configs import parser
from tqdm import tqdm

from lerobot_lidea.dataset import contract
from lerobot_lidea.dataset.chunk_writer import ChunkWriter
from lerobot_lidea.sim.experts import ScriptedExpert
from lerobot_lidea.sim.recording import (
    EpisodeResult,
    SimJob,
    dataset_settings,
    observation_to_frame,
    stage_summary,
    write_sim_dataset,
)
from lerobot_lidea.sim.scene import parse_embodiment
from lerobot_lidea.sim.tasks import make_task
from lerobot_lidea.utils.cli import command
from lerobot_lidea.utils.flags import check_minimums

# Rendered images smaller than this are refused (the camera model and the masks need a few pixels).
MIN_IMAGE_SIZE = 16
OPTION_MINIMUMS = {
    "num_episodes": 1,
    "seed": 0,
    "image_width": MIN_IMAGE_SIZE,
    "image_height": MIN_IMAGE_SIZE,
    "episode_length": 1,
    "num_workers": 1,
    "episodes_per_shard": 1,
}

# Steps the scene keeps running after the expert's last waypoint (the result must persist, e.g. the block
# stays).
SETTLE_STEPS = 3


@dataclass
class SimDemosConfig:
    task: str = "stack"
    embodiment: str = "robot"  # robot | human
    num_episodes: int = 10
    repo_id: str = "local/lidea_sim_demos"
    root: str | None = None  # required unless --render=false
    seed: int = 0
    ood: bool = False
    image_width: int = 640
    image_height: int = 480
    depth_noise: bool = True
    use_videos: bool = False
    render: bool = True  # false: evaluate the experts only (no dataset)
    episode_length: int | None = None  # default: the task's
    keep_failed: bool = False
    num_workers: int = 1
    episodes_per_shard: int = 10

    def __post_init__(self) -> None:
        check_minimums(self, OPTION_MINIMUMS, optional=("episode_length",))
        make_task(self.task)  # validates the name
        parse_embodiment(self.embodiment)
        if self.render and self.root is None:
            raise ValueError(
                "--root is required to write a dataset (or pass --render=false to only evaluate)"
            )


def make_demo_env(cfg: SimDemosConfig):
    from lerobot_lidea.sim.env import LideaTabletopEnv

    return LideaTabletopEnv(
        task=cfg.task,
        embodiment=cfg.embodiment,
        obs_type="pixels_agent_pos" if cfg.render else "state",
        observation_width=cfg.image_width,
        observation_height=cfg.image_height,
        depth_noise=cfg.depth_noise,
        ood=cfg.ood,
        episode_length=cfg.episode_length,
    )


def run_demo_episode(env, episode_index: int, seed: int, on_frame=None) -> EpisodeResult:
    """One scripted episode on ``env``; ``on_frame(frame)`` receives each recorded frame (contract keys)."""
    observation, _ = env.reset(seed=seed)
    expert = ScriptedExpert(env.sim, np.random.default_rng([seed, 1]))
    human = env.sim.embodiment is contract.Embodiment.HUMAN
    info = {"stages": np.zeros(len(env.stage_names()), dtype=bool)}
    settle, num_frames = 0, 0
    for _ in range(env.unwrapped._max_episode_steps):
        action = expert.act()
        next_observation, _, _, _, info = env.step(action)
        if on_frame is not None:
            recorded_action = next_observation["agent_pos"] if human else action
            on_frame(observation_to_frame(observation, recorded_action))
        num_frames += 1
        observation = next_observation
        settle = settle + 1 if expert.done else 0
        if settle >= SETTLE_STEPS:
            break
    return EpisodeResult(episode_index, seed, [bool(s) for s in info["stages"]], num_frames, kept=False)


def write_demo_shard(cfg: SimDemosConfig, episode_indices: Sequence[int], root: Path) -> list[EpisodeResult]:
    """Record a shard's episodes into a dataset at ``root`` (created at the first kept episode)."""
    env = make_demo_env(cfg)
    features = contract.demo_features(cfg.image_height, cfg.image_width, use_videos=cfg.use_videos)
    results = []
    try:
        with ChunkWriter(root, dataset_settings(cfg.repo_id, features, cfg.use_videos)) as writer:
            for episode_index in episode_indices:
                buffer: list[dict] = []
                result = run_demo_episode(env, episode_index, cfg.seed + episode_index, buffer.append)
                result.kept = result.success or cfg.keep_failed
                if result.kept:
                    writer.write_episode(buffer, env.task_description)
                results.append(result)
    finally:
        env.close()
    return results


def evaluate_experts(cfg: SimDemosConfig) -> list[EpisodeResult]:
    """Run the experts without rendering; per-episode stage results."""
    env = make_demo_env(cfg)
    try:
        results = []
        for episode_index in tqdm(range(cfg.num_episodes), desc=f"{cfg.task}/{cfg.embodiment}", unit="ep"):
            results.append(run_demo_episode(env, episode_index, cfg.seed + episode_index))
        return results
    finally:
        env.close()


@command("lidea-sim-demos")
@parser.wrap()
def main(cfg: SimDemosConfig) -> None:
    logging.basicConfig(level=logging.INFO)
    stage_names = make_task(cfg.task).stage_names
    if cfg.render:
        job = SimJob(
            cfg,
            cfg.num_episodes,
            cfg.episodes_per_shard,
            write_demo_shard,
            f"{cfg.task}/{cfg.embodiment} demos",
        )
        results = write_sim_dataset(job, Path(cfg.root), cfg.num_workers)
        print(f"wrote {sum(r.kept for r in results)} episodes to {cfg.root}")
    else:
        results = evaluate_experts(cfg)
    print(
        f"{cfg.task} / {cfg.embodiment}{' / OOD' if cfg.ood else ''}: {stage_summary(results, stage_names)}"
    )


if __name__ == "__main__":
    main()
