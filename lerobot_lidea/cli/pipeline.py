"""The README's main job: the whole LIDEA pipeline on an embedded simulated default, through the real CLIs.

Stages (each one a command a user would run; logs in ``<output_dir>/logs/``):

1. ``filter_and_fill``: a robot and a human frame rendered in MuJoCo, filter-and-fill, before/after picture.
2. ``robot_demos`` / ``human_demos``: ``lidea-sim-demos`` scripted demonstrations for both embodiments.
3. ``validate``: ``lidea-validate-dataset`` on both datasets.
4. ``merge``: LeRobot's ``aggregate_datasets`` → one robot + human dataset.
5. ``train_robot_only`` / ``train_robot_human``: ``lerobot-train --config_path=configs/lidea_tiny.yaml``.
6. ``eval_robot_only`` / ``eval_robot_human``: ``lerobot-eval --env.type=lidea_tabletop`` in the simulator.
7. ``report``: success per stage and loss curves (``lidea-report``) → ``report/report.md`` + PNGs.

A finished stage leaves ``.stages/<name>.done``; rerunning the command skips finished stages and redoes an
interrupted one from scratch (its partial output is removed first), so nothing half-written is ever reused.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from lerobot_lidea.cli.report import write_report
from lerobot_lidea.cli.stages import merge_datasets, run_console_script, run_stage
from lerobot_lidea.sim.tasks import make_task

PRESETS = Path(__file__).resolve().parents[1] / "configs"  # also the repository's configs/ (a symlink)


@dataclass
class PipelineConfig:
    """Sizes of the embedded default; every field is a ``--pipeline.<name>`` flag of ``lidea-demo``."""

    task: str = "stack"
    num_robot_episodes: int = 6
    num_human_episodes: int = 12
    human_sampling_ratio: float = 0.5
    image_width: int = 128
    image_height: int = 96
    train_steps: int = 200
    train_batch_size: int = 8
    eval_episodes: int = 5
    seed: int = 0
    policy_preset: str = str(PRESETS / "lidea_tiny.yaml")
    stages: list[str] = field(default_factory=list)  # empty = all

    def __post_init__(self) -> None:
        make_task(self.task)
        for name in ("num_robot_episodes", "num_human_episodes", "train_steps", "eval_episodes"):
            if getattr(self, name) < 1:
                raise ValueError(f"pipeline.{name} must be >= 1, got {getattr(self, name)}")
        if not 0.0 <= self.human_sampling_ratio <= 1.0:
            raise ValueError(
                f"pipeline.human_sampling_ratio must be in [0, 1], got {self.human_sampling_ratio}"
            )
        if not Path(self.policy_preset).is_file():
            raise FileNotFoundError(f"pipeline.policy_preset: no such file {self.policy_preset}")


class Pipeline:
    """Runs the stages in order, resumably; ``run_frames`` renders and aligns the filter-and-fill frames."""

    def __init__(self, cfg: PipelineConfig, output_dir: Path, run_frames: Callable[[Path], None]):
        self.cfg = cfg
        self.out = output_dir
        self.run_frames = run_frames
        self.logs = output_dir / "logs"
        self.markers = output_dir / ".stages"
        self.data = output_dir / "data"

    # ---------------------------------------------------------------- stages

    def stages(self) -> list[tuple[str, Callable[[], None], list[Path]]]:
        """(name, action, outputs it owns) in execution order."""
        c = self.cfg
        robot, human, mixed = self.data / "robot", self.data / "human", self.data / "robot_human"
        stages = [
            (
                "filter_and_fill",
                lambda: self.run_frames(self.out / "filter_and_fill"),
                [self.out / "filter_and_fill"],
            ),
            ("robot_demos", lambda: self._demos("robot", c.num_robot_episodes, robot, c.seed), [robot]),
            (
                "human_demos",
                lambda: self._demos("human", c.num_human_episodes, human, c.seed + 10_000),
                [human],
            ),
            (
                "validate",
                lambda: [
                    self._run(
                        "validate", ["lidea-validate-dataset", f"--repo_id=local/{d.name}", f"--root={d}"]
                    )
                    for d in (robot, human)
                ],
                [],
            ),
            ("merge", lambda: merge_datasets([robot, human], mixed), [mixed]),
        ]
        for run, dataset, ratio in (
            ("robot_only", robot, None),
            ("robot_human", mixed, c.human_sampling_ratio),
        ):
            run_dir = self.out / run
            stages.append(
                (
                    f"train_{run}",
                    lambda r=run_dir, d=dataset, q=ratio: self._train(r, d, q),
                    [run_dir / "train", run_dir / "train.log"],
                )
            )
            stages.append((f"eval_{run}", lambda r=run_dir: self._eval(r), [run_dir / "eval"]))
        stages.append(("report", self._report, [self.out / "report"]))
        if c.stages:
            unknown = set(c.stages) - {name for name, _, _ in stages}
            if unknown:
                raise ValueError(f"pipeline.stages: unknown stage(s) {sorted(unknown)}")
            stages = [s for s in stages if s[0] in c.stages]
        return stages

    def run(self) -> Path:
        self.logs.mkdir(parents=True, exist_ok=True)
        self.markers.mkdir(parents=True, exist_ok=True)
        for name, action, outputs in tqdm(self.stages(), desc="lidea pipeline", unit="stage"):
            run_stage(name, action, outputs, self.markers)
        return self.out / "report" / "report.md"

    # ---------------------------------------------------------------- helpers

    def _run(self, log_name: str, argv: list[str], log_path: Path | None = None) -> None:
        run_console_script(argv, log_path or self.logs / f"{log_name}.log")

    def _demos(self, embodiment: str, episodes: int, root: Path, seed: int) -> None:
        c = self.cfg
        self._run(
            f"{embodiment}_demos",
            [
                "lidea-sim-demos",
                f"--task={c.task}",
                f"--embodiment={embodiment}",
                f"--num_episodes={episodes}",
                f"--repo_id=local/{root.name}",
                f"--root={root}",
                f"--seed={seed}",
                f"--image_width={c.image_width}",
                f"--image_height={c.image_height}",
            ],
        )

    def _train(self, run_dir: Path, dataset: Path, human_ratio: float | None) -> None:
        c = self.cfg
        run_dir.mkdir(parents=True, exist_ok=True)
        argv = [
            "lerobot-train",
            f"--config_path={c.policy_preset}",
            f"--dataset.repo_id=local/{dataset.name}",
            f"--dataset.root={dataset}",
            f"--output_dir={run_dir / 'train'}",
            f"--steps={c.train_steps}",
            f"--batch_size={c.train_batch_size}",
            f"--save_freq={c.train_steps}",
            "--log_freq=10",
            "--policy.device=cpu",
            "--policy.push_to_hub=false",
            "--env_eval_freq=0",
            f"--seed={c.seed}",
        ]
        if human_ratio is not None:
            argv.append(f"--policy.human_sampling_ratio={human_ratio}")
        self._run("train", argv, log_path=run_dir / "train.log")

    def _eval(self, run_dir: Path) -> None:
        c = self.cfg
        self._run(
            "eval",
            [
                "lerobot-eval",
                f"--policy.path={run_dir / 'train' / 'checkpoints' / 'last' / 'pretrained_model'}",
                "--env.type=lidea_tabletop",
                f"--env.task={c.task}",
                f"--env.observation_width={c.image_width}",
                f"--env.observation_height={c.image_height}",
                f"--eval.n_episodes={c.eval_episodes}",
                "--eval.batch_size=1",
                "--policy.device=cpu",
                f"--output_dir={run_dir / 'eval'}",
                f"--seed={c.seed + 777}",
            ],
            log_path=run_dir / "eval.log",
        )

    def _report(self) -> None:
        runs = {"robot only": self.out / "robot_only", "robot + human": self.out / "robot_human"}
        num_stages = len(make_task(self.cfg.task).stage_names)
        write_report(runs, self.out / "report", num_stages, title=f"LIDEA {self.cfg.task}")
