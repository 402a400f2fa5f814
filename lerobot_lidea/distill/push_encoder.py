"""Publishing a distilled encoder to the Hugging Face Hub with a generated model card.

Everything up to the upload runs offline: the card (``hub_cards/encoder_card.md``, a Jinja template filled
from the encoder's ``distillation.json`` and, optionally, an ``align_report.json``) is written to the encoder
folder as ``README.md``; ``--dry_run=true`` stops there.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

from huggingface_hub import HfApi, ModelCard, ModelCardData

from lerobot_lidea.distill.trainer import PROVENANCE_FILE

DEFAULT_CARD_TEMPLATE = Path(__file__).resolve().parents[1] / "hub_cards" / "encoder_card.md"
STAGE_DESCRIPTIONS = {
    0: "self-supervised pre-training: the EMA teacher of a DINO + iBOT + KoLeo self-distillation on one "
    "image stream",
    1: "human -> pseudo-robot: the student E_P matches the frozen DINOv3 teacher E_H on paired frames",
    2: "pseudo-robot -> real robot: the student E_R matches the frozen stage-1 encoder E_P on paired frames",
}
DINOV3_LICENSE_LINK = "https://ai.meta.com/resources/models-and-libraries/dinov3-license/"


@dataclass
class PushEncoderConfig:
    # A lidea-distill output directory (its encoder/ folder is published) or the encoder folder itself.
    path: str = ""
    repo_id: str = ""
    # align_report.json written by lidea-align-report, whose summary goes into the card.
    align_report: str | None = None
    private: bool = False
    dry_run: bool = False
    card_template: str = str(DEFAULT_CARD_TEMPLATE)
    commit_message: str = "Upload LIDEA distilled encoder"


def resolve_encoder_dir(path: str | Path) -> Path:
    """``DIR/encoder`` for a distillation output, else ``DIR``; checks that it is a distilled encoder."""
    path = Path(path)
    encoder = path / "encoder" if (path / "encoder").is_dir() else path
    if not (encoder / "config.json").is_file() or not (encoder / PROVENANCE_FILE).is_file():
        raise FileNotFoundError(
            f"{path} is not a lidea-distill output: expected config.json and {PROVENANCE_FILE} in {encoder}"
        )
    return encoder


def _objective(provenance: dict) -> str:
    weights = provenance["loss_weights"]
    if provenance["head_mode"] == "warmup":
        return (
            f"{weights['dino']} L_DINO + {weights['ibot']} L_iBOT + {weights['koleo']} L_KoLeo "
            f"(DINOv3 prototype heads, Sinkhorn-Knopp targets; {provenance['head_warmup_steps']} "
            "head warm-up steps with both backbones frozen)"
        )
    return (
        f"head-free feature variant: {weights['dino']} CLS cosine distance + {weights['ibot']} patch "
        f"cosine distance + {weights['koleo']} L_KoLeo"
    )


def render_card(
    encoder_dir: Path, repo_id: str, template: str | Path, align_report: str | Path | None
) -> ModelCard:
    provenance = json.loads((encoder_dir / PROVENANCE_FILE).read_text())
    config = json.loads((encoder_dir / "config.json").read_text())
    alignment = json.loads(Path(align_report).read_text())["summary"] if align_report else None
    teacher = provenance["teacher"]
    pairs_repo = provenance["pairs"]["repo_id"]
    card_data = ModelCardData(
        license="other",
        license_name="dinov3-license",
        license_link=DINOV3_LICENSE_LINK,
        library_name="transformers",
        pipeline_tag="image-feature-extraction",
        tags=[
            "lerobot",
            "lidea",
            "dinov3",
            "robotics",
            "feature-distillation",
            f"stage-{provenance['stage']}",
        ],
        # Hub metadata may only name hub repositories, not local folders.
        base_model=None if Path(teacher).exists() else teacher,
        datasets=None if provenance["pairs"]["root"] else [pairs_repo],
    )
    crops = provenance["crops"]
    return ModelCard.from_template(
        card_data,
        template_path=str(template),
        model_name=repo_id.split("/")[-1],
        repo_id=repo_id,
        stage=provenance["stage"],
        stage_description=STAGE_DESCRIPTIONS[provenance["stage"]],
        teacher=teacher,
        teacher_image_key=provenance["teacher_image_key"],
        student_image_key=provenance["student_image_key"],
        n_global=crops["n_global"],
        n_local=crops["n_local"],
        global_size=crops["global_size"],
        local_size=crops["local_size"],
        roi_prob=crops["roi_prob"] if provenance["stage"] == 1 else 0.0,
        pairs_repo_id=pairs_repo,
        num_pairs=provenance["pairs"]["num_pairs"],
        num_episodes=provenance["pairs"]["num_episodes"],
        objective=_objective(provenance),
        steps=provenance["steps"],
        global_batch_size=provenance["global_batch_size"],
        num_processes=provenance["num_processes"],
        mixed_precision=provenance["mixed_precision"],
        lidea_version=provenance["lidea_version"],
        final_metrics=provenance["final_metrics"],
        alignment=alignment,
        patch_size=config["patch_size"],
        pos_embed_rescale=config.get("pos_embed_rescale"),
    )


def push_encoder(cfg: PushEncoderConfig) -> Path | str:
    """Writes ``README.md`` into the encoder folder; uploads the folder unless ``dry_run``.

    Returns the card path (dry run) or the URL of the upload commit.
    """
    if not cfg.path:
        raise ValueError("the encoder folder is required: lidea-push-encoder DIR --repo_id=user/name")
    if cfg.repo_id.count("/") != 1:
        raise ValueError(f"--repo_id must look like 'user_or_org/name', got {cfg.repo_id!r}")
    if not Path(cfg.card_template).is_file():
        raise FileNotFoundError(f"--card_template={cfg.card_template!r} does not exist")
    encoder_dir = resolve_encoder_dir(cfg.path)
    card = render_card(encoder_dir, cfg.repo_id, cfg.card_template, cfg.align_report)
    card_path = encoder_dir / "README.md"
    partial = encoder_dir / "README.md.partial"
    card.save(partial)
    os.replace(partial, card_path)
    if cfg.dry_run:
        return card_path
    api = HfApi()
    api.create_repo(cfg.repo_id, repo_type="model", private=cfg.private, exist_ok=True)
    commit = api.upload_folder(
        repo_id=cfg.repo_id, folder_path=encoder_dir, repo_type="model", commit_message=cfg.commit_message
    )
    return commit.commit_url
