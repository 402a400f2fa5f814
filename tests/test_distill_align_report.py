"""lidea-align-report: sequence-similarity curves, JSON numbers and PCA figure."""

import json
import re

import pytest
import torch

from lerobot_lidea.distill.align_report import AlignReportConfig, changed_patches, run_report
from lerobot_lidea.distill.cli_align_report import main as report_main
from lerobot_lidea.distill.config import PairsConfig
from lerobot_lidea.distill.encoders import make_tiny_dinov3
from lerobot_lidea.distill.synthetic_pairs import write_synthetic_pairs
from lerobot_lidea.vision.dinov3 import load_encoder, save_encoder


@pytest.fixture(scope="module")
def assets(tmp_path_factory):
    root = tmp_path_factory.mktemp("report")
    teacher = make_tiny_dinov3(root / "teacher")
    pairs = write_synthetic_pairs(root / "pairs", stage=1, n_episodes=3, n_frames=5, height=32, width=32)
    return {"teacher": teacher, "pairs": pairs}


def report(assets, student, output, **overrides) -> dict:
    cfg = AlignReportConfig(
        teacher=str(assets["teacher"]),
        student=str(student),
        pairs=PairsConfig("local/pairs", str(assets["pairs"])),
        output_dir=str(output),
        device="cpu",
        **overrides,
    )
    return run_report(cfg)


def test_identical_encoders_leave_the_gap_unchanged(assets, tmp_path, capsys):
    report_main(
        [
            f"--teacher={assets['teacher']}",
            f"--student={assets['teacher']}",
            "--pairs.repo_id=local/pairs",
            f"--pairs.root={assets['pairs']}",
            f"--output_dir={tmp_path}",
            "--device=cpu",
        ]
    )
    assert "in_sequence_mean" in capsys.readouterr().out
    result = json.loads((tmp_path / "align_report.json").read_text())
    curves, summary = result["curves"], result["summary"]
    assert result["domains"] == {
        "teacher": "observation.images.human",
        "student": "observation.images.pseudo_robot",
    }
    assert result["num_sequences"] == 3 and result["frames_per_sequence"] == [5, 5, 5]
    assert len(curves["in_sequence"]) == 5
    assert curves["in_sequence"][0] == pytest.approx(1.0, abs=1e-5)
    assert curves["cross_domain_aligned"] == pytest.approx(curves["cross_domain_unaligned"], abs=1e-6)
    assert summary["paired_cosine_aligned"] == pytest.approx(summary["paired_cosine_unaligned"], abs=1e-6)
    assert summary["gap_closed_fraction"] == pytest.approx(0.0, abs=1e-4)
    # The drawn hand and gripper differ in pixels, so there are differing patches, and they are less similar
    # across domains than the average patch.
    assert 0.0 < summary["differing_patch_share"] < 1.0
    assert summary["differing_patch_cosine_aligned"] == pytest.approx(
        summary["differing_patch_cosine_unaligned"], abs=1e-6
    )
    assert summary["differing_patch_cosine_unaligned"] < summary["paired_patch_cosine_unaligned"]
    for name in ("sequence_similarity.png", "pca_patches.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_perturbed_student_changes_the_aligned_numbers(assets, tmp_path):
    # A student whose patch embedding is perturbed gives different, still valid, numbers.
    student = load_encoder(assets["teacher"])
    with torch.no_grad():
        student.embeddings.patch_embeddings.weight.mul_(3.0)
    save_encoder(student, tmp_path / "student")
    result = report(assets, tmp_path / "student", tmp_path / "out", max_frames=3, max_episodes=2)
    assert result["frames_per_sequence"] == [3, 3]
    summary = result["summary"]
    assert summary["paired_cosine_aligned"] != pytest.approx(summary["paired_cosine_unaligned"], abs=1e-4)
    assert all(-1.0 <= value <= 1.0 for key, value in summary.items() if key != "gap_closed_fraction")


def test_changed_patches_marks_only_patches_whose_pixels_differ():
    images_a = torch.zeros(2, 3, 16, 16)
    images_b = images_a.clone()
    images_b[0, :, 8:16, 0:8] = 0.5  # the bottom-left patch of frame 0
    images_b[1, :, 0, 0] = 0.5  # one pixel: mean difference 0.5 / 64 in that patch, below the threshold
    changed = changed_patches(images_a, images_b, patch=8, threshold=0.05)
    assert changed.tolist() == [[False, False, True, False], [False, False, False, False]]


def test_student_image_key_selects_the_student_domain(assets, tmp_path):
    # The teacher on the human frames as "student domain": the cross-domain curves become in-sequence ones.
    summary = report(
        assets, assets["teacher"], tmp_path / "same", student_image_key="observation.images.human"
    )["summary"]
    assert summary["paired_cosine_unaligned"] == pytest.approx(1.0, abs=1e-5)
    assert summary["differing_patch_share"] == 0.0 and summary["differing_patch_cosine_aligned"] is None
    with pytest.raises(ValueError, match="lacks \\['observation.images.robot'\\]"):
        report(assets, assets["teacher"], tmp_path / "x", student_image_key="observation.images.robot")


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"max_frames": 0}, "--max_frames must be >= 1"),
        ({"batch_size": 0}, "--batch_size must be >= 1"),
        ({"pca_sequence": -1}, "--pca_sequence must be >= 0"),
        ({"changed_patch_threshold": 1.5}, "--changed_patch_threshold must be in [0, 1]"),
        ({"image_size": (0, 64)}, "--image_size must be >= 1"),
    ],
)
def test_out_of_range_numeric_options_are_rejected_by_name(changes, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        AlignReportConfig(**changes)
