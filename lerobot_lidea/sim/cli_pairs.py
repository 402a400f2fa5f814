"""``lidea-sim-pairs``: strictly paired images for transitive distillation, as a contract LeRobotDataset.

    lidea-sim-pairs --stage=1 --task=stack --num_frames=2000 --repo_id=local/pairs_s1 --root=data/pairs_s1 \\
        [--seed=0] [--num_workers=2] [--image_width=640 --image_height=480]

Stage 1: ``observation.images.human`` (a scripted human demo frame) + ``observation.images.pseudo_robot`` (the
same state with the hand replaced by the arm posed at the fitted virtual gripper). Stage 2:
``observation.images.pseudo_robot`` (a robot demo frame, rendered style) + ``observation.images.robot`` (the
same frame in the real-like style). Every frame has ``observation.roi_box``. One episode = one sequence: a
scripted episode sampled every ``frame_stride`` control steps, at most ``frames_per_sequence`` pairs; sequence
i uses seed ``seed + i``, so the output only depends on the arguments, not on the sharding.
"""

import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from lerobot.configs import parser

from lerobot_lidea.dataset import contract
from lerobot_lidea.dataset.chunk_writer import ChunkWriter
from lerobot_lidea.dataset.frames import pair_frame
from lerobot_lidea.sim.camera import D415Config
from lerobot_lidea.sim.experts import ScriptedExpert
from lerobot_lidea.sim.pairs import render_stage1_pair, render_stage2_pair
from lerobot_lidea.sim.recording import EpisodeResult, SimJob, dataset_settings, write_sim_dataset
from lerobot_lidea.sim.scene import SimConfig, TabletopSim
from lerobot_lidea.sim.tasks import StageTracker, make_task
from lerobot_lidea.utils.cli import command
from lerobot_lidea.utils.flags import check_minimums

MIN_IMAGE_SIZE = 16
OPTION_MINIMUMS = {
    "num_frames": 1,
    "seed": 0,
    "image_width": MIN_IMAGE_SIZE,
    "image_height": MIN_IMAGE_SIZE,
    "frames_per_sequence": 1,
    "frame_stride": 1,
    "num_workers": 1,
    "sequences_per_shard": 1,
}


@dataclass
class SimPairsConfig:
    stage: int = 1
    task: str = "stack"
    num_frames: int = 200
    repo_id: str = "local/lidea_sim_pairs"
    root: str = "outputs/lidea_sim_pairs"
    seed: int = 0
    ood: bool = False
    image_width: int = 640
    image_height: int = 480
    frames_per_sequence: int = 20
    frame_stride: int = 3
    use_videos: bool = False
    num_workers: int = 1
    sequences_per_shard: int = 5
    # Stage 1: also write observation.images.robot, the pseudo-robot state in the real-like style (triplets
    # for checking E_H(I_H) ~ E_R(I_R) after both stages).
    real_like_robot: bool = False

    def __post_init__(self) -> None:
        if self.stage not in (1, 2):
            raise ValueError(f"--stage must be 1 or 2, got {self.stage}")
        if self.real_like_robot and self.stage != 1:
            raise ValueError(
                "--real_like_robot=true is for --stage=1 (stage-2 pairs always have the robot image)"
            )
        make_task(self.task)  # validates the name
        check_minimums(self, OPTION_MINIMUMS)

    @property
    def pair_keys(self) -> tuple[str, str]:
        if self.stage == 1:
            return contract.PAIR_HUMAN_KEY, contract.PAIR_PSEUDO_ROBOT_KEY
        return contract.PAIR_PSEUDO_ROBOT_KEY, contract.PAIR_ROBOT_KEY


def record_pair_sequence(sim: TabletopSim, cfg: SimPairsConfig, seed: int, on_pair) -> list[bool]:
    """Run one scripted episode, passing every ``frame_stride``-th state's pair to ``on_pair``; its stages."""
    rng = np.random.default_rng(seed)
    sim.reset("human" if cfg.stage == 1 else "robot", rng, ood=cfg.ood)
    expert = ScriptedExpert(sim, np.random.default_rng([seed, 1]))
    stages = StageTracker(sim.task.stage_names)
    num_pairs, q_previous = 0, None
    for step in range(sim.task.max_episode_steps):
        if expert.done or num_pairs >= cfg.frames_per_sequence:
            break
        sim.apply_action(expert.act())
        stages.update(sim.task.stage_conditions(sim))
        if step % cfg.frame_stride == cfg.frame_stride - 1:
            if cfg.stage == 1:
                pair = render_stage1_pair(sim, q_previous, rng if cfg.real_like_robot else None)
                q_previous = pair.pseudo_robot.joints
            else:
                pair = render_stage2_pair(sim, rng)
            on_pair(pair)
            num_pairs += 1
    return list(stages.reached)


def write_pair_shard(cfg: SimPairsConfig, sequences: Sequence[int], root: Path) -> list[EpisodeResult]:
    """Record a shard's pair sequences into a dataset at ``root``, one episode each."""
    camera = D415Config(width=cfg.image_width, height=cfg.image_height)
    sim = TabletopSim(make_task(cfg.task), SimConfig(camera=camera))
    first_key, second_key = cfg.pair_keys
    features = contract.pair_features(
        cfg.stage,
        cfg.image_height,
        cfg.image_width,
        use_videos=cfg.use_videos,
        with_robot=cfg.real_like_robot,
    )
    results = []
    try:
        with ChunkWriter(root, dataset_settings(cfg.repo_id, features, cfg.use_videos)) as writer:
            for sequence in sequences:
                frames = []
                frames_wanted = min(
                    cfg.frames_per_sequence, cfg.num_frames - sequence * cfg.frames_per_sequence
                )
                seed = cfg.seed + sequence

                def add(pair, frames=frames, frames_wanted=frames_wanted):
                    if len(frames) < frames_wanted:
                        images = {first_key: pair.first, second_key: pair.second}
                        if pair.real_like_robot is not None:
                            images[contract.PAIR_ROBOT_KEY] = pair.real_like_robot
                        frames.append(pair_frame(images, pair.roi_box))

                stages = record_pair_sequence(sim, cfg, seed, add)
                writer.write_episode(frames, sim.task.description)
                results.append(EpisodeResult(sequence, seed, stages, len(frames), kept=True))
    finally:
        sim.close()
    return results


@command("lidea-sim-pairs")
@parser.wrap()
def main(cfg: SimPairsConfig) -> None:
    logging.basicConfig(level=logging.INFO)
    num_sequences = math.ceil(cfg.num_frames / cfg.frames_per_sequence)
    job = SimJob(
        cfg,
        num_sequences,
        cfg.sequences_per_shard,
        write_pair_shard,
        f"stage-{cfg.stage} {cfg.task} pair sequences",
    )
    results = write_sim_dataset(job, Path(cfg.root), cfg.num_workers)
    print(
        f"wrote {sum(r.num_frames for r in results)} stage-{cfg.stage} pairs in {len(results)} sequences "
        f"to {cfg.root}"
    )


if __name__ == "__main__":
    main()
