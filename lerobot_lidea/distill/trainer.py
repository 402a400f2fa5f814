"""Distillation training loop on ``accelerate``: one device, or many GPUs/nodes via ``accelerate launch``.

Stages 1 and 2 distil a frozen teacher into the student; stage 0 pre-trains self-supervised (DINOv3's recipe
at small scale): the teacher starts as a copy of the student and follows it as an EMA (backbone and heads),
and the exported encoder is that EMA teacher, as in DINO.

Output layout::

    DIR/distill_config.yaml            the resolved config (reuse with --config_path=... --resume=true)
    DIR/checkpoints/<step:06d>/        accelerate state (student + heads, optimizer, scheduler, RNG, teacher
    heads)
                                       + training_state.json; written to a temporary folder, then renamed
    DIR/checkpoints/last               symlink to the newest complete checkpoint
    DIR/encoder/                       the trained student as a transformers folder + distillation.json

Every random choice is a function of ``(seed, step)`` or ``(seed, epoch, sample)``, or lives in the RNG state
that ``accelerator.save_state`` stores, so a resumed run reproduces the uninterrupted one exactly.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import time
from pathlib import Path

import draccus
import torch
from accelerate import Accelerator, DistributedDataParallelKwargs
from accelerate.logging import get_logger
from accelerate.utils import set_seed
from torch.utils.data import DataLoader
from tqdm.auto import tqdm

from lerobot_lidea import __version__
from lerobot_lidea.distill.config import DistillConfig
from lerobot_lidea.distill.crops import DistillViews
from lerobot_lidea.distill.encoders import load_teacher, make_student
from lerobot_lidea.distill.heads import PrototypeHeads, ema_update_
from lerobot_lidea.distill.masking import make_ibot_masks
from lerobot_lidea.distill.objective import DistillObjective, TeacherView, teacher_patch_targets
from lerobot_lidea.distill.optim import make_optimizer, teacher_momentum, teacher_temperature
from lerobot_lidea.distill.pairs_dataset import (
    EpochSampler,
    PairViewsDataset,
    check_pair_keys,
    mixed_seed,
    open_pairs_dataset,
    pair_image_keys,
)
from lerobot_lidea.distill.student import DistillStudent
from lerobot_lidea.vision.dinov3 import encode, save_encoder

logger = get_logger(__name__)  # logs on the main process only

CONFIG_FILE = "distill_config.yaml"
STATE_FILE = "training_state.json"
PROVENANCE_FILE = "distillation.json"
# Fields that may change when resuming; everything else must match the saved config.
RESUMABLE_FIELDS = {"steps", "resume", "log_freq", "save_freq", "num_workers", "wandb", "output_dir"}


def _config_dict(cfg: DistillConfig) -> dict:
    return json.loads(json.dumps(dataclasses.asdict(cfg)))


def _check_resumable(cfg: DistillConfig, output: Path) -> None:
    saved = draccus.parse(DistillConfig, config_path=output / CONFIG_FILE, args=[])
    current, previous = _config_dict(cfg), _config_dict(saved)
    changed = sorted(key for key in current if key not in RESUMABLE_FIELDS and current[key] != previous[key])
    if changed:
        raise ValueError(
            f"cannot resume {output}: {changed} differ from {output / CONFIG_FILE}; only "
            f"{sorted(RESUMABLE_FIELDS)} "
            "may change on resume"
        )


def check_process_count(num_processes: int, environ: dict[str, str] | None = None) -> None:
    """Refuses to run when a launcher started ``WORLD_SIZE`` processes but ``accelerate`` sees another number.

    Each process would then act as the only one and they would overwrite each other's checkpoints (e.g.
    ``torchrun`` on CPU without ``ACCELERATE_USE_CPU=1``).
    """
    world_size = int((os.environ if environ is None else environ).get("WORLD_SIZE", "1"))
    if world_size != num_processes:
        raise RuntimeError(
            f"WORLD_SIZE={world_size} processes were launched but accelerate runs {num_processes}; launch "
            "with `accelerate launch --multi_gpu --num_processes=N ...` on GPUs, or on CPU with "
            "`ACCELERATE_USE_CPU=1 torchrun --nproc_per_node=N ...`"
        )


def _make_heads(hidden_size: int, cfg: DistillConfig) -> PrototypeHeads:
    head = cfg.head
    return PrototypeHeads(
        hidden_size,
        head.n_prototypes,
        head.ibot_n_prototypes,
        head.hidden_dim,
        head.bottleneck_dim,
        head.n_layers,
    )


class Distiller:
    """Owns the models, optimisation and checkpointing of one distillation run."""

    def __init__(self, cfg: DistillConfig):
        cfg.validate_paths()
        self.cfg = cfg
        self.output = cfg.output_path
        self_supervised = cfg.stage == 0
        warmup = cfg.head_mode == "warmup" and cfg.head.warmup_steps > 0 and not self_supervised
        self.accelerator = Accelerator(
            mixed_precision="no" if cfg.mixed_precision == "fp32" else cfg.mixed_precision,
            log_with="wandb" if cfg.wandb.enable else None,
            step_scheduler_with_optimizer=False,
            # The frozen backbone of the head warm-up takes no part in the loss.
            kwargs_handlers=[DistributedDataParallelKwargs(find_unused_parameters=warmup)],
        )
        check_process_count(self.accelerator.num_processes)
        self._prepare_output_dir()
        set_seed(cfg.seed)
        device = self.accelerator.device

        self.teacher = load_teacher(cfg.teacher).to(device)
        backbone = make_student(self.teacher, cfg.student_pos_embed_rescale)
        if self_supervised:  # the EMA teacher changes: checkpointed with the run
            self.accelerator.register_for_checkpointing(self.teacher)
        self.patch_size = backbone.config.patch_size
        for size in (*cfg.crops.teacher_size, cfg.crops.global_size, cfg.crops.local_size):
            if size % self.patch_size:
                raise ValueError(
                    f"crop sizes {cfg.crops} must be multiples of the teacher's patch size {self.patch_size}"
                )
        heads = self.teacher_heads = None
        if cfg.head_mode == "warmup":
            heads = _make_heads(backbone.config.hidden_size, cfg)
            self.teacher_heads = _make_heads(backbone.config.hidden_size, cfg)
            self.teacher_heads.load_state_dict(heads.state_dict())
            self.teacher_heads.requires_grad_(False)
            self.teacher_heads.to(device)
            self.accelerator.register_for_checkpointing(self.teacher_heads)
        student = DistillStudent(backbone, heads)
        optimizer, scheduler = make_optimizer(backbone, heads, cfg)

        pairs = open_pairs_dataset(cfg.pairs)
        self.image_keys = pair_image_keys(cfg.stage, cfg.pairs.image_key)
        check_pair_keys(pairs, self.image_keys, cfg.stage)
        self.num_pairs, self.num_episodes = len(pairs), pairs.num_episodes
        dataset = PairViewsDataset(
            pairs, *self.image_keys, DistillViews(cfg.crops, use_roi=cfg.stage == 1), cfg.seed
        )
        loader = DataLoader(
            dataset,
            batch_size=cfg.batch_size,
            sampler=EpochSampler(len(dataset), cfg.seed),
            num_workers=cfg.num_workers,
            drop_last=True,
            pin_memory=device.type == "cuda",
        )
        self.student, self.optimizer, self.loader, self.scheduler = self.accelerator.prepare(
            student, optimizer, loader, scheduler
        )
        if len(self.loader) == 0:
            raise ValueError(
                f"the pair dataset has {len(dataset)} frames, fewer than one batch of "
                f"--batch_size={cfg.batch_size} "
                f"on each of {self.accelerator.num_processes} processes"
            )
        self.objective = DistillObjective(cfg)

    # ----------------------------------------------------------------------------------------------- set-up
    def _prepare_output_dir(self) -> None:
        config_file = self.output / CONFIG_FILE
        if self.cfg.resume:
            if not (self.output / "checkpoints" / "last").exists():
                raise FileNotFoundError(f"--resume=true but {self.output}/checkpoints/last does not exist")
            _check_resumable(self.cfg, self.output)
            return
        if self.output.exists() and any(self.output.iterdir()):
            raise FileExistsError(
                f"--output_dir={self.output} exists and is not empty; pass --resume=true to continue "
                "that run or choose a new directory"
            )
        self.accelerator.wait_for_everyone()  # every process has checked before the main one writes
        if self.accelerator.is_main_process:
            self.output.mkdir(parents=True, exist_ok=True)
            with open(config_file, "w") as file:
                draccus.dump(self.cfg, file)
        self.accelerator.wait_for_everyone()

    # ----------------------------------------------------------------------------------------------- training
    def train_step(self, batch: dict[str, torch.Tensor], step: int) -> dict[str, torch.Tensor]:
        cfg = self.cfg
        self_supervised = cfg.stage == 0
        in_warmup = cfg.head_mode == "warmup" and step < cfg.head.warmup_steps and not self_supervised
        batch_size, n_global = batch["global_crops"].shape[:2]
        global_crops = batch["global_crops"].transpose(0, 1).flatten(0, 1)
        local_crops = batch["local_crops"].transpose(0, 1).flatten(0, 1)
        grid_hw = (cfg.crops.global_size // self.patch_size,) * 2
        mask_generator = torch.Generator().manual_seed(
            mixed_seed(cfg.seed, step, self.accelerator.process_index)
        )
        masks = make_ibot_masks(
            n_global * batch_size,
            grid_hw,
            cfg.loss.mask_probability,
            cfg.loss.mask_ratio,
            mask_generator,
            cfg.loss.mask_min_patches,
        ).to(self.accelerator.device)

        with torch.no_grad(), self.accelerator.autocast():
            teacher_tokens = encode(self.teacher, global_crops if self_supervised else batch["teacher"])
        if self_supervised:  # one teacher view per global crop, its own patches the iBOT targets
            teacher = TeacherView(
                cls=teacher_tokens.cls.float(), patch_targets=teacher_tokens.patches.float(), n_views=n_global
            )
        else:
            boxes = batch["global_boxes"].transpose(0, 1).flatten(0, 1)
            teacher = TeacherView(
                cls=teacher_tokens.cls.float(),
                patch_targets=teacher_patch_targets(teacher_tokens.patch_map(), boxes, n_global, grid_hw),
            )
        student_out = self.student(global_crops, local_crops, masks, train_backbone=not in_warmup)
        losses = self.objective(
            student_out, teacher, masks, self.teacher_heads, teacher_temperature(step, cfg)
        )
        self.accelerator.backward(losses["loss"])

        student = self.accelerator.unwrap_model(self.student)
        parts = [student.heads.dino, student.heads.ibot] if student.heads is not None else []
        if not in_warmup:
            parts.insert(0, student.backbone)
        for part in parts:
            self.accelerator.clip_grad_norm_(part.parameters(), cfg.optim.grad_clip)
        self.optimizer.step()
        self.scheduler.step()
        self.optimizer.zero_grad(set_to_none=True)
        if in_warmup or self_supervised:
            momentum = teacher_momentum(step, cfg)
            self.teacher_heads.ema_update_(student.heads, momentum)
            if self_supervised:
                ema_update_(self.teacher, student.backbone, momentum)
        return {
            **{key: value.detach() for key, value in losses.items()},
            "roi_crop_share": batch["local_is_roi"].float().mean() if batch["local_is_roi"].numel() else 0.0,
        }

    def train(self) -> Path:
        cfg, accelerator = self.cfg, self.accelerator
        step = self.load_checkpoint() if cfg.resume else 0
        if cfg.wandb.enable:
            wandb_kwargs = {"entity": cfg.wandb.entity, "mode": cfg.wandb.mode, "dir": str(self.output)}
            accelerator.init_trackers(
                cfg.wandb.project, config=_config_dict(cfg), init_kwargs={"wandb": wandb_kwargs}
            )
        batches_per_epoch = len(self.loader)
        pairs_per_step = cfg.batch_size * accelerator.num_processes
        window: dict[str, float] = {}
        window_steps, window_start = 0, time.perf_counter()
        last_metrics: dict[str, float] = {}
        progress = tqdm(
            total=cfg.steps,
            initial=step,
            desc=f"distill stage {cfg.stage}",
            disable=not accelerator.is_main_process,
        )
        while step < cfg.steps:
            epoch, done_in_epoch = divmod(step, batches_per_epoch)
            self.loader.set_epoch(epoch)
            epoch_loader = (
                accelerator.skip_first_batches(self.loader, done_in_epoch) if done_in_epoch else self.loader
            )
            for batch in epoch_loader:
                metrics = self.train_step(batch, step)
                step += 1
                window_steps += 1
                for key, value in metrics.items():
                    window[key] = window.get(key, 0.0) + float(value)
                progress.update(1)
                if step % cfg.log_freq == 0 or step == cfg.steps:
                    elapsed = time.perf_counter() - window_start
                    last_metrics = {key: value / window_steps for key, value in window.items()}
                    last_metrics["pairs_per_s"] = window_steps * pairs_per_step / max(elapsed, 1e-9)
                    last_metrics["lr_backbone"] = self.scheduler.get_last_lr()[0]
                    last_metrics["teacher_temp"] = teacher_temperature(step, cfg)
                    accelerator.log(last_metrics, step=step)
                    progress.set_postfix(
                        loss=f"{last_metrics['loss']:.4f}", pairs_s=f"{last_metrics['pairs_per_s']:.1f}"
                    )
                    logger.info(
                        "step %d %s", step, {key: round(value, 5) for key, value in last_metrics.items()}
                    )
                    window, window_steps, window_start = {}, 0, time.perf_counter()
                if step % cfg.save_freq == 0 or step == cfg.steps:
                    self.save_checkpoint(step)
                if step >= cfg.steps:
                    break
        progress.close()
        encoder_dir = self.export_encoder(last_metrics)
        accelerator.end_training()
        return encoder_dir

    # ----------------------------------------------------------------------------------------------- state
    def save_checkpoint(self, step: int) -> Path:
        """Writes ``checkpoints/<step>`` atomically (temporary folder + rename) and repoints ``last``."""
        accelerator = self.accelerator
        root = self.output / "checkpoints"
        final, partial = root / f"{step:06d}", root / f".partial_{step:06d}"
        if accelerator.is_main_process and partial.exists():
            shutil.rmtree(partial)
        accelerator.wait_for_everyone()
        accelerator.save_state(str(partial))
        accelerator.wait_for_everyone()
        if accelerator.is_main_process:
            (partial / STATE_FILE).write_text(json.dumps({"step": step}))
            if final.exists():
                shutil.rmtree(final)
            partial.rename(final)
            link = root / ".last_tmp"
            link.unlink(missing_ok=True)
            link.symlink_to(final.name)
            os.replace(link, root / "last")
        accelerator.wait_for_everyone()
        return final

    def load_checkpoint(self) -> int:
        last = (self.output / "checkpoints" / "last").resolve()
        self.accelerator.load_state(str(last))
        step = json.loads((last / STATE_FILE).read_text())["step"]
        logger.info("resumed from %s at step %d", last, step)
        return step

    def export_encoder(self, metrics: dict[str, float]) -> Path:
        """Saves the student backbone (stage 0: the EMA teacher) to ``DIR/encoder`` (atomically) with its
        provenance."""
        target = self.output / "encoder"
        if self.accelerator.is_main_process:
            partial = self.output / ".encoder_partial"
            if partial.exists():
                shutil.rmtree(partial)
            exported = (
                self.teacher if self.cfg.stage == 0 else self.accelerator.unwrap_model(self.student).backbone
            )
            save_encoder(exported, partial)
            (partial / PROVENANCE_FILE).write_text(json.dumps(self.provenance(metrics), indent=2))
            if target.exists():
                shutil.rmtree(target)
            partial.rename(target)
        self.accelerator.wait_for_everyone()
        return target

    def provenance(self, metrics: dict[str, float]) -> dict:
        cfg = self.cfg
        return {
            "lidea_version": __version__,
            "stage": cfg.stage,
            "teacher": cfg.teacher,
            "exported": "ema_teacher" if cfg.stage == 0 else "student",
            "teacher_image_key": self.image_keys[0],
            "student_image_key": self.image_keys[1],
            "pairs": {
                "repo_id": cfg.pairs.repo_id,
                "root": cfg.pairs.root,
                "num_pairs": self.num_pairs,
                "num_episodes": self.num_episodes,
            },
            "head_mode": cfg.head_mode,
            "head_warmup_steps": cfg.head.warmup_steps if cfg.head_mode == "warmup" else 0,
            "steps": cfg.steps,
            "global_batch_size": cfg.batch_size * self.accelerator.num_processes,
            "num_processes": self.accelerator.num_processes,
            "mixed_precision": cfg.mixed_precision,
            "crops": _config_dict(cfg)["crops"],
            "loss_weights": {
                "dino": cfg.loss.dino_weight,
                "ibot": cfg.loss.ibot_weight,
                "koleo": cfg.loss.koleo_weight,
            },
            "final_metrics": metrics,
        }


def train(cfg: DistillConfig) -> Path:
    """Runs a distillation and returns the ``DIR/encoder`` folder."""
    return Distiller(cfg).train()
