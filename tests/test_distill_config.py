"""The YAML presets in configs/ parse into DistillConfig and keep the stage rules."""

from pathlib import Path

import draccus
import pytest
from draccus.utils import ParsingError

from lerobot_lidea.distill.config import DistillConfig

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


@pytest.mark.parametrize("name", ["distill_tiny", "distill_stage1_vitb16", "distill_stage2_vitb16"])
def test_presets_parse(name):
    cfg = draccus.parse(DistillConfig, config_path=CONFIGS / f"{name}.yaml", args=["--output_dir=unused"])
    assert cfg.crops.teacher_size[0] % 8 == 0 and cfg.crops.global_size % 8 == 0
    if cfg.stage == 2:
        assert cfg.crops.roi_prob == 0.0


def test_paper_scale_presets_use_dinov3_vitb16_in_bf16():
    stage1 = draccus.parse(DistillConfig, config_path=CONFIGS / "distill_stage1_vitb16.yaml", args=[])
    assert stage1.teacher == "facebook/dinov3-vitb16-pretrain-lvd1689m"
    assert stage1.mixed_precision == "bf16" and stage1.head_mode == "warmup"
    assert (stage1.crops.n_global, stage1.crops.n_local, stage1.loss.koleo_weight) == (2, 8, 0.1)
    stage2 = draccus.parse(DistillConfig, config_path=CONFIGS / "distill_stage2_vitb16.yaml", args=[])
    assert stage2.stage == 2 and stage2.teacher.endswith("distill_stage1/encoder")


def test_cli_overrides_reach_nested_fields():
    cfg = draccus.parse(
        DistillConfig,
        config_path=CONFIGS / "distill_tiny.yaml",
        args=["--stage=2", "--crops.roi_prob=0", "--head_mode=warmup", "--lr=3e-4", "--pairs.root=/x"],
    )
    assert (cfg.stage, cfg.head_mode, cfg.lr, cfg.pairs.root) == (2, "warmup", 3e-4, "/x")
    # draccus wraps the config's ValueError; the cause names the offending option.
    with pytest.raises(ParsingError) as error:
        draccus.parse(
            DistillConfig, config_path=CONFIGS / "distill_tiny.yaml", args=["--stage=2", "--crops.n_local=2"]
        )
    assert "--crops.roi_prob must be 0 for stage 2" in str(error.value.__cause__)
    # Without local crops there are no RoInt crops, so the tiny preset runs stage 2 as it is.
    assert (
        draccus.parse(DistillConfig, config_path=CONFIGS / "distill_tiny.yaml", args=["--stage=2"]).stage == 2
    )


@pytest.mark.parametrize(
    ("flag", "message"),
    [
        ("--crops.color_jitter_prob=1.5", "--crops.color_jitter_prob must be in [0, 1]"),
        ("--crops.local_size=0", "--crops.local_size must be >= 1"),
        ("--crops.hue=0.7", "--crops.hue must be in [0, 0.5]"),
        ("--crops.local_scale=[0.5,0.1]", "--crops.local_scale must be (low, high)"),
        ("--loss.teacher_temp=0", "--loss.teacher_temp must be > 0"),
        ("--loss.mask_probability=nan", "--loss.mask_probability must be finite"),
        ("--head.teacher_momentum=1.2", "--head.teacher_momentum must be in [0, 1]"),
        ("--head.n_prototypes=0", "--head.n_prototypes must be >= 1"),
        ("--optim.betas=[0.9,1.0]", "--optim.betas must be in [0, 1)"),
        ("--optim.layer_decay=0", "--optim.layer_decay must be in (0, 1]"),
        ("--lr=-1e-4", "--lr must be > 0"),
        ("--save_freq=0", "--save_freq must be >= 1"),
    ],
)
def test_out_of_range_numeric_options_are_rejected_by_name(flag, message):
    with pytest.raises(ParsingError) as error:
        draccus.parse(DistillConfig, config_path=CONFIGS / "distill_tiny.yaml", args=[flag])
    assert message in str(error.value.__cause__)
