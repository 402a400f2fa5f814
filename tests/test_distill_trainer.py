"""Distillation training: frozen teacher, trained student, warm-up phases, exact resume, encoder export."""

import dataclasses
import json
from pathlib import Path

import draccus
import pytest
import torch
from safetensors.torch import load_file
from transformers import AutoModel

from lerobot_lidea.distill.align_report import AlignReportConfig, run_report
from lerobot_lidea.distill.cli_distill import main as distill_main
from lerobot_lidea.distill.config import CropsConfig, DistillConfig, HeadConfig, OptimConfig, PairsConfig
from lerobot_lidea.distill.encoders import make_tiny_dinov3
from lerobot_lidea.distill.synthetic_pairs import write_synthetic_pairs
from lerobot_lidea.distill.trainer import Distiller

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


@pytest.fixture(scope="module")
def assets(tmp_path_factory):
    root = tmp_path_factory.mktemp("distill")
    return {
        "teacher": make_tiny_dinov3(root / "teacher"),
        "stage1": write_synthetic_pairs(
            root / "pairs1", stage=1, n_episodes=2, n_frames=4, height=32, width=32
        ),
        "stage2": write_synthetic_pairs(
            root / "pairs2", stage=2, n_episodes=1, n_frames=4, height=32, width=32
        ),
    }


def tiny_config(assets, output, stage=1, **overrides) -> DistillConfig:
    values = {
        "stage": stage,
        "teacher": str(assets["teacher"]),
        "pairs": PairsConfig(repo_id="local/pairs", root=str(assets[f"stage{stage}"])),
        "output_dir": str(output),
        "steps": 5,
        "batch_size": 4,
        "lr": 1e-3,
        "head_mode": "warmup",
        "head": HeadConfig(
            n_prototypes=32, ibot_n_prototypes=32, bottleneck_dim=16, hidden_dim=32, warmup_steps=2
        ),
        "crops": CropsConfig(
            teacher_size=(32, 32),
            global_size=32,
            local_size=16,
            n_local=2,
            roi_prob=0.5 if stage == 1 else 0.0,
        ),
        "optim": OptimConfig(lr_warmup_steps=1),
        "num_workers": 0,
        "log_freq": 1,
        "save_freq": 1,
        "seed": 7,
    }
    values.update(overrides)
    return DistillConfig(**values)


def checkpoint_weights(path) -> dict[str, torch.Tensor]:
    """Raw tensors of an accelerate checkpoint (``backbone.*`` and ``heads.*`` of the student)."""
    return load_file(str(path / "model.safetensors"))


def model_weights(path) -> dict[str, torch.Tensor]:
    return AutoModel.from_pretrained(path).state_dict()


def test_warmup_run_freezes_teacher_then_trains_student(assets, tmp_path):
    distiller = Distiller(tiny_config(assets, tmp_path / "run"))
    encoder_dir = distiller.train()
    teacher_file = model_weights(assets["teacher"])
    for name, value in distiller.teacher.state_dict().items():
        torch.testing.assert_close(value, teacher_file[name], rtol=0, atol=0)

    # Phase 0 (steps 1-2): the student backbone is frozen, only the heads move.
    backbone_key = "backbone.model.layer.0.mlp.up_proj.weight"
    after_warmup = checkpoint_weights(tmp_path / "run" / "checkpoints" / "000002")
    torch.testing.assert_close(after_warmup[backbone_key], teacher_file["model.layer.0.mlp.up_proj.weight"])
    after_init = checkpoint_weights(tmp_path / "run" / "checkpoints" / "000001")
    assert not torch.equal(
        after_init["heads.dino.last_layer.weight"], after_warmup["heads.dino.last_layer.weight"]
    )

    # Phase 1: the student backbone changes; the exported encoder is a transformers folder.
    changed = [n for n, v in model_weights(encoder_dir).items() if not torch.equal(v, teacher_file[n])]
    assert "model.layer.0.mlp.up_proj.weight" in changed
    provenance = json.loads((encoder_dir / "distillation.json").read_text())
    assert provenance["stage"] == 1 and provenance["teacher"] == str(assets["teacher"])
    assert provenance["pairs"]["num_pairs"] == 8
    assert set(provenance["final_metrics"]) >= {
        "loss",
        "dino",
        "ibot",
        "koleo",
        "cls_cosine",
        "patch_cosine",
        "pairs_per_s",
    }
    assert (tmp_path / "run" / "checkpoints" / "last").resolve().name == "000005"


class SimulatedCrashError(Exception):
    pass


class CrashingDistiller(Distiller):
    """Dies at the start of step ``crash_at`` (its checkpoints up to that step are on disk)."""

    crash_at = 3

    def train_step(self, batch, step):
        if step == self.crash_at:
            raise SimulatedCrashError
        return super().train_step(batch, step)


def test_resume_reproduces_the_uninterrupted_run(assets, tmp_path):
    # 8 pairs / batch 4 = 2 batches per epoch: resuming at step 3 (after the warm-up) skips 1 batch of epoch 1
    full = Distiller(tiny_config(assets, tmp_path / "full")).train()
    with pytest.raises(SimulatedCrashError):
        CrashingDistiller(tiny_config(assets, tmp_path / "part")).train()
    assert (tmp_path / "part" / "checkpoints" / "last").resolve().name == "000003"
    resumed = Distiller(tiny_config(assets, tmp_path / "part", resume=True)).train()
    expected, actual = model_weights(full), model_weights(resumed)
    assert expected.keys() == actual.keys()
    for name in expected:
        torch.testing.assert_close(actual[name], expected[name], rtol=0, atol=0)
    full_state = checkpoint_weights(tmp_path / "full" / "checkpoints" / "last")
    resumed_state = checkpoint_weights(tmp_path / "part" / "checkpoints" / "last")
    for name in full_state:  # student heads too
        torch.testing.assert_close(resumed_state[name], full_state[name], rtol=0, atol=0)


def test_feature_mode_stage_two_trains_without_heads(assets, tmp_path):
    distiller = Distiller(tiny_config(assets, tmp_path / "run", stage=2, head_mode="feature", steps=2))
    assert distiller.teacher_heads is None
    encoder_dir = distiller.train()
    teacher_file = model_weights(assets["teacher"])
    assert any(not torch.equal(v, teacher_file[n]) for n, v in model_weights(encoder_dir).items())
    provenance = json.loads((encoder_dir / "distillation.json").read_text())
    assert provenance["teacher_image_key"] == "observation.images.pseudo_robot"
    assert provenance["student_image_key"] == "observation.images.robot"


def test_output_dir_and_resume_guards(assets, tmp_path):
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "file").write_text("x")
    with pytest.raises(FileExistsError, match="--resume=true"):
        Distiller(tiny_config(assets, tmp_path / "busy"))
    with pytest.raises(FileNotFoundError, match="checkpoints/last"):
        Distiller(tiny_config(assets, tmp_path / "empty", resume=True))
    Distiller(
        tiny_config(
            assets,
            tmp_path / "run",
            steps=3,
            head=HeadConfig(
                n_prototypes=32, ibot_n_prototypes=32, bottleneck_dim=16, hidden_dim=32, warmup_steps=1
            ),
        )
    ).train()
    with pytest.raises(ValueError, match="'lr'"):
        Distiller(tiny_config(assets, tmp_path / "run", steps=4, resume=True, lr=5e-3))


def stage_zero_config(assets, output, **overrides) -> DistillConfig:
    pairs = PairsConfig(
        repo_id="local/pairs", root=str(assets["stage2"]), image_key="observation.images.robot"
    )
    return dataclasses.replace(tiny_config(assets, output, stage=2, **{"pairs": pairs, **overrides}), stage=0)


def test_stage_zero_self_distils_into_an_ema_teacher(assets, tmp_path):
    distiller = Distiller(stage_zero_config(assets, tmp_path / "run"))
    initial = model_weights(assets["teacher"])
    encoder_dir = distiller.train()
    student = distiller.accelerator.unwrap_model(distiller.student).backbone.state_dict()
    exported = model_weights(encoder_dir)
    key = "model.layer.0.mlp.up_proj.weight"
    # The exported encoder is the EMA teacher: it moved from the initialisation, less far than the student.
    torch.testing.assert_close(exported[key], distiller.teacher.state_dict()[key], rtol=0, atol=0)
    teacher_step = (exported[key] - initial[key]).norm()
    student_step = (student[key] - initial[key]).norm()
    assert 0 < teacher_step < student_step
    # Every momentum of the run is below 1, so the EMA is a strict blend: never equal to either side.
    assert not torch.equal(exported[key], student[key])
    provenance = json.loads((encoder_dir / "distillation.json").read_text())
    assert provenance["stage"] == 0 and provenance["exported"] == "ema_teacher"
    assert provenance["teacher_image_key"] == provenance["student_image_key"] == "observation.images.robot"
    assert all(torch.isfinite(torch.tensor(v)) for v in provenance["final_metrics"].values())


def test_stage_zero_resume_restores_the_ema_teacher(assets, tmp_path):
    full = Distiller(stage_zero_config(assets, tmp_path / "full")).train()
    with pytest.raises(SimulatedCrashError):
        CrashingDistiller(stage_zero_config(assets, tmp_path / "part")).train()
    resumed = Distiller(stage_zero_config(assets, tmp_path / "part", resume=True)).train()
    expected, actual = model_weights(full), model_weights(resumed)
    for name in expected:
        torch.testing.assert_close(actual[name], expected[name], rtol=0, atol=0)


def test_stage_zero_config_errors(assets, tmp_path):
    with pytest.raises(ValueError, match="--head_mode=warmup"):
        stage_zero_config(assets, tmp_path / "run", head_mode="feature")
    no_key = PairsConfig(repo_id="local/pairs", root=str(assets["stage2"]))
    with pytest.raises(ValueError, match="--pairs.image_key"):
        Distiller(stage_zero_config(assets, tmp_path / "run", pairs=no_key))
    wrong_key = PairsConfig(
        repo_id="local/pairs", root=str(assets["stage2"]), image_key="observation.images.x"
    )
    with pytest.raises(ValueError, match="observation.images.x is not a feature.*observation.images.robot"):
        Distiller(stage_zero_config(assets, tmp_path / "run", pairs=wrong_key))


def test_stage_one_needs_human_images(assets, tmp_path):
    with pytest.raises(ValueError, match="lacks \\['observation.images.human'\\]"):
        Distiller(tiny_config(assets, tmp_path / "run", pairs=PairsConfig("local/p", str(assets["stage2"]))))


def test_cli_with_yaml_preset_and_overrides(assets, tmp_path):
    config_path = tmp_path / "preset.yaml"
    with open(config_path, "w") as file:
        draccus.dump(tiny_config(assets, tmp_path / "unused", head_mode="feature"), file)
    distill_main([f"--config_path={config_path}", f"--output_dir={tmp_path / 'cli'}", "--steps=1"])
    assert (tmp_path / "cli" / "encoder" / "config.json").is_file()
    assert "steps: 1" in (tmp_path / "cli" / "distill_config.yaml").read_text()


def test_tiny_preset_raises_paired_similarity_on_its_training_pairs(assets, tmp_path):
    """The tiny preset (head-free) must move the student's features of I_P towards the teacher's of I_H."""
    cfg = draccus.parse(
        DistillConfig,
        config_path=CONFIGS / "distill_tiny.yaml",
        args=[
            f"--teacher={assets['teacher']}",
            "--pairs.repo_id=local/pairs",
            f"--pairs.root={assets['stage1']}",
            f"--output_dir={tmp_path / 'run'}",
            "--steps=40",
            "--batch_size=4",
            "--crops.teacher_size=[32,32]",
            "--crops.global_size=32",
            "--save_freq=40",
        ],
    )
    encoder_dir = Distiller(cfg).train()
    summary = run_report(
        AlignReportConfig(
            teacher=str(assets["teacher"]),
            student=str(encoder_dir),
            pairs=PairsConfig("local/pairs", str(assets["stage1"])),
            output_dir=str(tmp_path / "report"),
            device="cpu",
        )
    )["summary"]
    assert summary["paired_patch_cosine_aligned"] > summary["paired_patch_cosine_unaligned"] + 0.01
    assert summary["paired_cosine_aligned"] > summary["paired_cosine_unaligned"]
    assert summary["cross_domain_aligned_mean"] > summary["cross_domain_unaligned_mean"]
