"""Presets, model-card templates and the robot description ship inside the package (wheels carry them)."""

from importlib.resources import files

from lerobot_lidea.cli.pipeline import PipelineConfig
from lerobot_lidea.distill.push_encoder import DEFAULT_CARD_TEMPLATE
from lerobot_lidea.policy.model_card import CARD_TEMPLATE

PACKAGE = files("lerobot_lidea")


def test_presets_and_templates_are_package_data():
    presets = ("lidea_tiny.yaml", "lidea_sim.yaml", "lidea_paper.yaml")
    presets += ("distill_tiny.yaml", "distill_stage1_vitb16.yaml")
    for name in presets:
        assert (PACKAGE / "configs" / name).is_file(), name
    for template in (CARD_TEMPLATE, DEFAULT_CARD_TEMPLATE):
        assert template.is_file() and str(template).startswith(str(PACKAGE)), template
    assert str(PipelineConfig().policy_preset).startswith(str(PACKAGE / "configs"))
    assert (PACKAGE / "assets" / "rizon4_2f85.urdf").is_file()
