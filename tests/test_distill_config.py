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
