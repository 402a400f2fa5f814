"""The Hub model card of a LIDEA policy, from ``hub_cards/lidea_policy_card.md`` (a Jinja template like
LeRobot's own, with an extra ``lidea`` section: encoders, cloud, action execution)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from huggingface_hub import ModelCard, ModelCardData
from lerobot.policies.pretrained import _build_card_context

if TYPE_CHECKING:
    from lerobot.configs.train import TrainPipelineConfig
    from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata

    from lerobot_lidea.policy.modeling_lidea import LideaPolicy

CARD_TEMPLATE = Path(__file__).resolve().parents[1] / "hub_cards" / "lidea_policy_card.md"


def render_model_card(
    policy: LideaPolicy,
    dataset_repo_id: str,
    license: str | None,
    tags: list[str] | None,
    cfg: TrainPipelineConfig | None = None,
    dataset_meta: LeRobotDatasetMetadata | None = None,
) -> ModelCard:
    """The filled-in card (not validated against the Hub, so it also works offline)."""
    config = policy.config
    card_data = ModelCardData(
        license=license or "apache-2.0",
        library_name="lerobot",
        pipeline_tag="robotics",
        tags=sorted(set(tags or []) | {"robotics", "lerobot", "lidea", "rise-2", "dinov3", "human-to-robot"}),
        model_name="lidea",
        datasets=dataset_repo_id,
    )
    context = _build_card_context(cfg, dataset_meta, config.input_features, config.output_features)
    context["policy_repo_id"] = config.repo_id
    context["lidea"] = {
        "camera": config.camera,
        "robot_encoder": config.robot_encoder or config.vision_backbone,
        "human_encoder": config.human_encoder or config.vision_backbone,
        "image_size": list(config.image_size),
        "voxel_size": config.voxel_size,
        "max_points": config.max_points,
        "chunk_size": config.chunk_size,
        "n_action_steps": config.n_action_steps,
        "temporal_ensemble_mode": config.temporal_ensemble_mode,
        "human_sampling_ratio": config.human_sampling_ratio,
        "trainable_params": f"{sum(p.numel() for p in policy.parameters() if p.requires_grad) / 1e6:.2f} M",
    }
    template = CARD_TEMPLATE.read_text(encoding="utf-8")
    return ModelCard.from_template(card_data, template_str=template, **context)
