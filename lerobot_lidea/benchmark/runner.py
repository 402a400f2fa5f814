"""Runs the benchmark's cells: shared data and encoder stages once, then per cell ``lerobot-train`` and
``lerobot-eval``, resumably (the stages of ``lerobot_lidea.cli.stages``).

Layout of ``--output_dir``::

    benchmark_config.json      the config and its fingerprint (a rerun must match it)
    data/<dataset>/            lidea-sim-demos datasets and their merges (aggregate_datasets)
    encoders/                  teacher/ (E_H, if written here), teacher_pretrained/encoder (E_H, if
                               pre-trained here), pairs_stage<s>/, stage<s>/encoder (E_P, E_R)
    train/<cell>/              lerobot-train output of a cell (shared by cells with ``trained_as``)
    eval/<cell>/               lerobot-eval output (eval_info.json)
    cells/<cell>.json          a finished cell's record; results.json / results.md / the Fig. 5 PNG
    logs/<stage>.log           every command's output
    .stages/<stage>.done       finished stages
"""

from __future__ import annotations

import datetime
import json
import os
import shlex
import subprocess
from collections.abc import Callable
from contextlib import redirect_stderr, redirect_stdout
from dataclasses import asdict, dataclass
from pathlib import Path

from tqdm import tqdm

from lerobot_lidea.benchmark.cells import BY_NAME, CELL_NAMES, Cell, select_cells
from lerobot_lidea.benchmark.config import BenchmarkConfig, policy_preset_backbone, preset_value
from lerobot_lidea.benchmark.results import eval_metrics, write_results
from lerobot_lidea.cli.report import parse_train_log
from lerobot_lidea.cli.stages import merge_datasets, run_console_script, run_stage, script_path, stage_seconds
from lerobot_lidea.sim.tasks import make_task
from lerobot_lidea.utils.cli import UsageError

CONFIG_FILE = "benchmark_config.json"
LOCK_FILE = ".lock"
PATCH_SIZE = 16  # the policy's patch grid for a non-random backbone (DINOv3's)
REPO_ROOT = Path(__file__).resolve().parents[2]


@dataclass
class Stage:
    """One resumable step: its exact command (shell syntax; an in-process step's description), what it runs,
    the outputs it owns (removed before a redo) and the stages it needs first."""

    name: str
    command: str
    action: Callable[[], object]
    outputs: list[Path]
    needs: tuple[str, ...] = ()


def check_encoder(source: str, flag: str) -> str:
    """``source`` (a local folder made absolute) if it is a DINOv3 folder or cached hub id with patch size 16,
    else a UsageError naming ``flag``."""
    from transformers import AutoConfig

    try:
        config = AutoConfig.from_pretrained(source)
    except (OSError, ValueError) as error:
        raise UsageError(
            f"{flag}={source!r}: no encoder there (a transformers DINOv3 folder with config.json, or a hub "
            "id in the local cache)"
        ) from error
    patch = getattr(config, "patch_size", None)
    if patch != PATCH_SIZE:
        raise UsageError(f"{flag}={source!r} has patch size {patch}; the policy needs {PATCH_SIZE}")
    return str(Path(source).resolve()) if Path(source).exists() else source


def write_random_teacher(path: Path, random_config: dict, seed: int) -> None:
    """The policy preset's seeded random-init DINOv3, saved as a transformers folder (E_H)."""
    from lerobot_lidea.policy.dense_encoder import build_dinov3
    from lerobot_lidea.vision.dinov3 import save_encoder

    save_encoder(build_dinov3("random-init", random_config, seed), path)


def git_commit() -> dict:
    """HEAD of the package's repository and whether its working tree has changes."""

    def git(*args: str) -> str:
        result = subprocess.run(["git", "-C", str(REPO_ROOT), *args], capture_output=True, text=True)
        return result.stdout.strip() if result.returncode == 0 else ""

    return {"commit": git("rev-parse", "HEAD") or "unknown", "dirty": bool(git("status", "--porcelain"))}


def _flatten(data: dict, prefix: str = "") -> dict:
    flat = {}
    for key, value in data.items():
        if isinstance(value, dict):
            flat.update(_flatten(value, f"{prefix}{key}."))
        else:
            flat[f"{prefix}{key}"] = value
    return flat


class Benchmark:
    """The stages of the selected cells and their records (see the module docstring for the layout)."""

    def __init__(self, cfg: BenchmarkConfig):
        cfg.validate()
        self.cfg = cfg
        self.cells = select_cells(cfg.cells)
        self.out = Path(cfg.output_dir).resolve()
        self.data, self.encoders = self.out / "data", self.out / "encoders"
        self.logs, self.markers = self.out / "logs", self.out / ".stages"
        self.stage_names = list(make_task(cfg.data.task).stage_names)
        self.stages: dict[str, Stage] = {}
        self.teacher = self._teacher()
        self.stage1 = self._distilled(1, cfg.encoders.stage1, self.teacher)
        self.stage2 = self._distilled(2, cfg.encoders.stage2, self.stage1)
        self._add_data_stages()
        for cell in self.cells:
            self._add_cell_stages(cell)

    # ---------------------------------------------------------------- stage graph

    def _add(self, stage: Stage) -> Stage:
        self.stages[stage.name] = stage
        return stage

    def _command(self, name: str, argv: list[str], outputs: list[Path], needs: tuple[str, ...] = ()) -> Stage:
        """A stage running one console script, logged to ``logs/<name>.log``."""
        log = self.logs / f"{name}.log"
        action = lambda: run_console_script(argv, log)  # noqa: E731
        return self._add(Stage(name, shlex.join(argv), action, [*outputs, log], needs))

    def _in_process(
        self,
        name: str,
        description: str,
        run: Callable[[], object],
        outputs: list[Path],
        needs: tuple[str, ...] = (),
    ) -> Stage:
        """A stage run in this process, its stdout and stderr (progress bars) in ``logs/<name>.log``."""
        log = self.logs / f"{name}.log"

        def action() -> None:
            log.parent.mkdir(parents=True, exist_ok=True)
            with open(log, "a") as stream, redirect_stdout(stream), redirect_stderr(stream):
                print(f"$ {description}", flush=True)
                run()

        return self._add(Stage(name, description, action, [*outputs, log], needs))

    def _teacher(self) -> str:
        """E_H: ``--encoders.teacher``, else the policy preset's backbone (a random-init one written here)."""
        self.teacher_stage = None
        if self.cfg.encoders.teacher:
            return check_encoder(self.cfg.encoders.teacher, "--encoders.teacher")
        backbone, random_config, seed = policy_preset_backbone(self.cfg.policy.preset)
        if backbone != "random-init":
            return check_encoder(backbone, f"--policy.preset ({self.cfg.policy.preset}) vision_backbone")
        if int(random_config.get("patch_size", PATCH_SIZE)) != PATCH_SIZE:
            raise UsageError(
                f"--policy.preset: random_vision_config.patch_size must be {PATCH_SIZE} to serve as E_H"
            )
        path = self.encoders / "teacher"
        description = f"(in-process) seeded random-init DINOv3 {random_config} seed {seed} -> {path}"
        self._in_process(
            "encoder_teacher", description, lambda: write_random_teacher(path, random_config, seed), [path]
        )
        self.teacher_stage = "encoder_teacher"
        preset = self.cfg.encoders.teacher_pretrain_preset
        if preset is None:
            return str(path)
        frames, out = self.data / "human", self.encoders / "teacher_pretrained"
        self._command(
            "pretrain_teacher",
            [
                "lidea-distill",
                f"--config_path={preset}",
                "--stage=0",
                f"--teacher={path}",
                f"--pairs.repo_id=local/{frames.name}",
                f"--pairs.root={frames}",
                f"--output_dir={out}",
                f"--seed={self.cfg.encoders.seed}",
            ],
            [out],
            ("encoder_teacher", f"data_{frames.name}"),
        )
        self.teacher_stage = "pretrain_teacher"
        return str(out / "encoder")

    def _distilled(self, stage: int, given: str | None, teacher: str) -> str:
        """E_P (stage 1) or E_R (stage 2): ``given``, else ``lidea-distill`` on ``lidea-sim-pairs`` here."""
        if given:
            return check_encoder(given, f"--encoders.stage{stage}")
        e, d = self.cfg.encoders, self.cfg.data
        pairs, out = self.encoders / f"pairs_stage{stage}", self.encoders / f"stage{stage}"
        self._command(
            f"pairs_stage{stage}",
            [
                "lidea-sim-pairs",
                f"--stage={stage}",
                f"--task={d.task}",
                f"--num_frames={e.pairs_frames}",
                f"--frames_per_sequence={e.frames_per_sequence}",
                f"--repo_id=local/{pairs.name}",
                f"--root={pairs}",
                f"--seed={getattr(e, f'stage{stage}_seed')}",
                f"--image_width={e.pairs_width}",
                f"--image_height={e.pairs_height}",
                f"--num_workers={d.num_workers}",
            ],
            [pairs],
        )
        teacher_stage = {1: self.teacher_stage, 2: "distill_stage1"}[stage]
        self._command(
            f"distill_stage{stage}",
            [
                "lidea-distill",
                f"--config_path={getattr(e, f'stage{stage}_preset')}",
                f"--stage={stage}",
                f"--teacher={teacher}",
                f"--pairs.repo_id=local/{pairs.name}",
                f"--pairs.root={pairs}",
                f"--output_dir={out}",
                *[
                    f"--{key}={value}"
                    for key, value in (("steps", e.steps), ("batch_size", e.batch_size))
                    if value is not None
                ],
                f"--seed={e.seed}",
                *e.extra_args,
            ],
            [out],
            (*([teacher_stage] if teacher_stage in self.stages else []), f"pairs_stage{stage}"),
        )
        return str(out / "encoder")

    def _add_data_stages(self) -> None:
        d = self.cfg.data

        def demos(name: str, embodiment: str, episodes: int, seed: int, ood: bool = False) -> None:
            root = self.data / name
            argv = [
                "lidea-sim-demos",
                f"--task={d.task}",
                f"--embodiment={embodiment}",
                f"--num_episodes={episodes}",
                f"--repo_id=local/{name}",
                f"--root={root}",
                f"--seed={seed}",
                f"--image_width={d.image_width}",
                f"--image_height={d.image_height}",
                f"--num_workers={d.num_workers}",
                f"--ood={str(ood).lower()}",
            ]
            self._command(f"data_{name}", argv, [root])

        def merge(name: str, parts: tuple[str, str]) -> None:
            roots, merged = [self.data / p for p in parts], self.data / name
            description = f"(in-process) lerobot aggregate_datasets({', '.join(map(str, roots))}) -> {merged}"
            tmp = merged.with_name(merged.name + ".tmp")
            needs = tuple(f"data_{p}" for p in parts)
            self._in_process(
                f"data_{name}", description, lambda: merge_datasets(roots, merged), [merged, tmp], needs
            )

        demos("robot_few", "robot", d.robot_demos_few, d.robot_seed)
        demos("robot_rest", "robot", d.robot_demos_all - d.robot_demos_few, d.robot_seed + d.robot_demos_few)
        demos("human", "human", d.human_demos, d.human_seed)
        demos("human_ood", "human", d.human_demos, d.ood_human_seed, ood=True)
        merge("robot_all", ("robot_few", "robot_rest"))
        merge("mix", ("robot_few", "human"))
        merge("mix_ood", ("robot_few", "human_ood"))

    @staticmethod
    def datasets(cell: Cell) -> tuple[str, str | None, str | None]:
        """(training dataset, its robot part, its human part) of a cell, as ``data/`` folder names."""
        robot = {"none": None, "few": "robot_few", "all": "robot_all"}[cell.robot]
        human = {"none": None, "in_distribution": "human", "ood": "human_ood"}[cell.human]
        if robot and human:
            return {"human": "mix", "human_ood": "mix_ood"}[human], robot, human
        return robot or human, robot, human

    def _robot_encoder(self, cell: Cell) -> tuple[str, tuple[str, ...]]:
        """E_R-side encoder of a cell and the stage that makes it (if made here)."""
        kind = cell.robot_encoder
        source = {"teacher": self.teacher, "stage1": self.stage1, "stage2": self.stage2}[kind]
        stage = {"teacher": self.teacher_stage, "stage1": "distill_stage1", "stage2": "distill_stage2"}[kind]
        return source, (stage,) if stage in self.stages else ()

    def _add_cell_stages(self, cell: Cell) -> None:
        c, trained = self.cfg, BY_NAME[cell.train_id]
        train_dir = self.out / "train" / trained.name
        if f"train_{trained.name}" not in self.stages:
            dataset, robot, human = self.datasets(trained)
            robot_encoder, encoder_stages = self._robot_encoder(trained)
            teacher_stage = (self.teacher_stage,) if self.teacher_stage else ()
            launcher = ["lerobot-train"]
            if c.policy.num_processes > 1:
                launcher = [
                    "accelerate",
                    "launch",
                    "--multi_gpu",  # with --cpu, accelerate would start one process
                    f"--num_processes={c.policy.num_processes}",
                    script_path("lerobot-train"),
                ]
            argv = [
                *launcher,
                f"--config_path={c.policy.preset}",
                f"--dataset.repo_id=local/{dataset}",
                f"--dataset.root={self.data / dataset}",
                f"--output_dir={train_dir}",
                *[
                    f"--{key}={value}"
                    for key, value in (
                        ("steps", c.policy.steps),
                        ("batch_size", c.policy.batch_size),
                        ("seed", c.policy.seed),
                    )
                    if value is not None
                ],
                f"--policy.device={c.policy.device}",
                "--policy.push_to_hub=false",
                "--env_eval_freq=0",
                f"--policy.vision_backbone={self.teacher}",
                f"--policy.human_encoder={self.teacher}",
                f"--policy.robot_encoder={robot_encoder}",
                f"--policy.filter_human={str(trained.filter_human).lower()}",
                f"--policy.filter_robot={str(trained.filter_robot).lower()}",
                f"--policy.fill_gripper={str(trained.fill_gripper).lower()}",
            ]
            if robot and human and c.policy.human_sampling_ratio is not None:
                argv.append(f"--policy.human_sampling_ratio={c.policy.human_sampling_ratio}")
            argv += c.policy.extra_args
            self._command(
                f"train_{trained.name}",
                argv,
                [train_dir],
                (f"data_{dataset}", *teacher_stage, *encoder_stages),
            )
        eval_dir = self.out / "eval" / cell.name
        argv = [
            "lerobot-eval",
            f"--policy.path={train_dir / 'checkpoints' / 'last' / 'pretrained_model'}",
            f"--policy.device={c.policy.device}",
            "--env.type=lidea_tabletop",
            f"--env.task={c.data.task}",
            f"--env.observation_width={c.data.image_width}",
            f"--env.observation_height={c.data.image_height}",
            f"--env.ood={str(cell.eval_ood).lower()}",
            *([f"--env.episode_length={c.eval.episode_length}"] if c.eval.episode_length else []),
            f"--eval.n_episodes={c.eval_episodes}",
            f"--eval.batch_size={c.eval.batch_size}",
            f"--output_dir={eval_dir}",
            f"--seed={c.eval_seed}",
            *c.eval.extra_args,
        ]
        self._command(f"eval_{cell.name}", argv, [eval_dir], (f"train_{trained.name}",))

    def closure(self, cell: Cell) -> list[Stage]:
        """The stages a cell needs, dependencies first."""
        order: list[Stage] = []

        def visit(name: str) -> None:
            stage = self.stages[name]
            if stage not in order:
                for need in stage.needs:
                    visit(need)
                order.append(stage)

        visit(f"eval_{cell.name}")
        return order

    # ---------------------------------------------------------------- output folder

    def prepare_output_dir(self) -> None:
        """Create the folder with the config's fingerprint, or check an existing one's (changes nothing)."""
        config_file = self.out / CONFIG_FILE
        fingerprint, fields = self.cfg.fingerprint(), self.cfg.fingerprint_fields()
        if self.out.exists() and any(self.out.iterdir()):
            if not config_file.is_file():
                raise UsageError(
                    f"--output_dir={self.out} is not empty and has no {CONFIG_FILE}: not a lidea-benchmark "
                    "folder; nothing was changed, choose a new or empty folder"
                )
            stored = json.loads(config_file.read_text())
            if stored.get("fingerprint") != fingerprint:
                old, new = _flatten(stored.get("fields", {})), _flatten(fields)
                differing = sorted(k for k in old.keys() | new.keys() if old.get(k) != new.get(k))
                raise UsageError(
                    f"--output_dir={self.out} was made by a different benchmark config (fingerprint "
                    f"{stored.get('fingerprint')}, this one {fingerprint}; differing: "
                    f"{', '.join(differing)}); "
                    "nothing was deleted: rerun with that config or choose another --output_dir"
                )
            return
        self.out.mkdir(parents=True, exist_ok=True)
        record = {"fingerprint": fingerprint, "fields": fields, "config": asdict(self.cfg)}
        config_file.write_text(json.dumps(record, indent=2) + "\n")

    def _lock(self) -> Path:
        """``.lock`` with this process's id; a clear error while another live process holds it."""
        lock = self.out / LOCK_FILE
        try:
            pid = int(lock.read_text().strip())
            os.kill(pid, 0)
        except (OSError, ValueError):
            pid = None  # no lock, or a dead process's
        if pid is not None and pid != os.getpid():
            raise UsageError(f"--output_dir={self.out} is in use by another lidea-benchmark (pid {pid})")
        lock.write_text(f"{os.getpid()}\n")
        return lock

    # ---------------------------------------------------------------- records

    def _episodes(self, dataset: str | None) -> int:
        if dataset is None:
            return 0
        return int(json.loads((self.data / dataset / "meta" / "info.json").read_text())["total_episodes"])

    def record(self, cell: Cell) -> dict:
        """A finished cell's record (``results.json`` entry) from its eval output, logs and stage times."""
        c, trained = self.cfg, BY_NAME[cell.train_id]
        _, robot, human = self.datasets(trained)
        owned = {f"eval_{cell.name}", *([f"train_{cell.name}"] if trained is cell else [])}
        commands = [
            {
                "stage": stage.name,
                "command": stage.command,
                "wall_time_s": stage_seconds(stage.name, self.markers),
                "shared": stage.name not in owned,
            }
            for stage in self.closure(cell)
        ]
        d, e = c.data, c.encoders
        train_seed = c.policy.seed if c.policy.seed is not None else preset_value(c.policy.preset, "seed")
        seeds = {"train": train_seed, "eval": [c.eval_seed, c.eval_seed + c.eval_episodes - 1]}
        robot_count = {"robot_few": d.robot_demos_few, "robot_all": d.robot_demos_all}.get(robot or "", 0)
        if robot:
            seeds["robot_demos"] = [d.robot_seed, d.robot_seed + robot_count - 1]
        if human:
            first = d.ood_human_seed if human == "human_ood" else d.human_seed
            seeds["human_demos"] = [first, first + d.human_demos - 1]
        distilled = {"stage1": (1,), "stage2": (1, 2)}.get(trained.robot_encoder, ())
        for stage in distilled:
            if f"distill_stage{stage}" in self.stages:
                seeds[f"pairs_stage{stage}"] = list(c.seed_ranges()[f"--encoders.stage{stage}_seed"])
                seeds["distill"] = e.seed
        loss = parse_train_log(self.logs / f"train_{trained.name}.log")
        return {
            "name": cell.name,
            "shows": cell.shows,
            "robot_demos": self._episodes(robot),
            "human_demos": self._episodes(human),
            "human_ood": trained.human == "ood",
            "eval_ood": cell.eval_ood,
            "robot_share": robot_count / d.robot_demos_all,
            "fig5": cell.fig5,
            **eval_metrics(self.out / "eval" / cell.name / "eval_info.json", len(self.stage_names)),
            "stage_names": self.stage_names,
            "final_loss": loss[-1][1] if loss else None,
            "encoders": {
                "human": self.teacher,
                "robot": self._robot_encoder(trained)[0],
                "robot_kind": trained.robot_encoder,
            },
            "filters": {
                "filter_human": trained.filter_human,
                "filter_robot": trained.filter_robot,
                "fill_gripper": trained.fill_gripper,
            },
            "trained_as": cell.trained_as,
            "wall_time_s": sum(x["wall_time_s"] or 0.0 for x in commands if not x["shared"]),
            "wall_time_with_shared_s": sum(x["wall_time_s"] or 0.0 for x in commands),
            "commands": commands,
            "seeds": seeds,
            "git_commit": git_commit(),
            "finished": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        }

    def _cell_file(self, cell: Cell) -> Path:
        return self.out / "cells" / f"{cell.name}.json"

    def write_results(self) -> Path:
        records = []
        for name in CELL_NAMES:
            path = self.out / "cells" / f"{name}.json"
            if path.is_file():
                records.append(json.loads(path.read_text()))
        c = self.cfg
        header = {
            "task": c.data.task,
            "stage_names": self.stage_names,
            "eval_episodes": c.eval_episodes,
            "eval_seeds": [c.eval_seed, c.eval_seed + c.eval_episodes - 1],
            "fingerprint": c.fingerprint(),
            "config": asdict(c),
        }
        done = {r["name"] for r in records}
        write_results(self.out, records, header, [n for n in CELL_NAMES if n not in done])
        return self.out / "results.json"

    # ---------------------------------------------------------------- run

    def run(self) -> Path:
        """Run every selected cell not finished yet; returns ``results.json``."""
        self.prepare_output_dir()
        lock = self._lock()
        try:
            self.write_results()
            for cell in tqdm(self.cells, desc="lidea-benchmark", unit="cell"):
                cell_file = self._cell_file(cell)
                if cell_file.is_file():
                    tqdm.write(f"[{cell.name}] finished earlier, skipped")
                    continue
                for stage in self.closure(cell):
                    run_stage(stage.name, stage.action, stage.outputs, self.markers)
                cell_file.parent.mkdir(parents=True, exist_ok=True)
                tmp = cell_file.with_name(f".{cell_file.name}.tmp")
                tmp.write_text(json.dumps(self.record(cell), indent=2) + "\n")
                os.replace(tmp, cell_file)
                self.write_results()
                tqdm.write(f"[{cell.name}] finished: {cell_file}")
        finally:
            lock.unlink(missing_ok=True)
        return self.out / "results.json"
