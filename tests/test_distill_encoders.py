"""DINOv3 encoder loading, token layout and the tiny random model helper."""

import pytest
import torch
from transformers import AutoModel, DINOv3ViTModel, ViTConfig, ViTModel

from lerobot_lidea.distill.encoders import load_teacher, make_student, make_tiny_dinov3
from lerobot_lidea.vision.dinov3 import encode, load_encoder


@pytest.fixture(scope="module")
def tiny_dir(tmp_path_factory):
    return make_tiny_dinov3(tmp_path_factory.mktemp("tiny") / "dinov3")


def test_tiny_model_loads_with_automodel(tiny_dir):
    model = AutoModel.from_pretrained(tiny_dir)
    assert isinstance(model, DINOv3ViTModel)
    assert model.config.num_register_tokens == 4


def test_encode_splits_cls_registers_and_patches(tiny_dir):
    model = load_teacher(tiny_dir)
    images = torch.randn(2, 3, 32, 48)
    tokens = encode(model, images)
    hidden = model(pixel_values=images).last_hidden_state
    assert hidden.shape[1] == 1 + 4 + 4 * 6
    torch.testing.assert_close(tokens.cls, hidden[:, 0])
    torch.testing.assert_close(tokens.patches, hidden[:, 5:])
    assert tokens.grid_hw == (4, 6)
    assert tokens.patch_map().shape == (2, model.config.hidden_size, 4, 6)
    torch.testing.assert_close(tokens.patch_map()[:, :, 1, 2], hidden[:, 5 + 1 * 6 + 2])


def test_encode_rejects_sizes_off_the_patch_grid(tiny_dir):
    with pytest.raises(ValueError, match="multiple of the encoder's patch size 8"):
        encode(load_teacher(tiny_dir), torch.randn(1, 3, 30, 32))


def test_teacher_is_frozen_and_student_is_an_independent_copy(tiny_dir):
    teacher = load_teacher(tiny_dir)
    assert not teacher.training and not any(p.requires_grad for p in teacher.parameters())
    student = make_student(teacher, pos_embed_rescale=None)
    assert student.training and all(p.requires_grad for p in student.parameters())
    assert student.config.pos_embed_rescale is None and teacher.config.pos_embed_rescale == 2.0
    with torch.no_grad():
        next(student.parameters()).add_(1.0)
    assert not torch.equal(next(student.parameters()), next(teacher.parameters()))
    # Without RoPE jitter the student is deterministic in train mode.
    images = torch.randn(1, 3, 16, 16)
    torch.testing.assert_close(encode(student, images).cls, encode(student, images).cls)


def test_load_encoder_errors_name_the_argument(tmp_path):
    with pytest.raises(FileNotFoundError, match="--teacher="):
        load_encoder(tmp_path / "missing")
    vit_dir = tmp_path / "vit"
    config = ViTConfig(
        hidden_size=8,
        num_hidden_layers=1,
        num_attention_heads=2,
        intermediate_size=16,
        image_size=16,
        patch_size=8,
    )
    ViTModel(config).save_pretrained(vit_dir)
    with pytest.raises(ValueError, match="--student=.*dinov3_vit"):
        load_encoder(vit_dir, "--student")
