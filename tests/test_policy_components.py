"""LIDEA policy building blocks: normalisation, augmentation, aligner, transformer, encoders, queues."""

import math

import pytest
import torch
from scipy.spatial.transform import Rotation
from torchvision.transforms import InterpolationMode
from torchvision.transforms.v2 import functional as TF
from transformers import DINOv3ViTConfig, DINOv3ViTModel

from lerobot_lidea.geometry.rotations import matrix_to_rot6d, rot6d_to_matrix
from lerobot_lidea.policy.action_ensemble import ChunkEnsembler
from lerobot_lidea.policy.action_normalization import ActionNormalizer
from lerobot_lidea.policy.augmentation import random_rigid_transforms, transform_points, transform_tcp_vectors
from lerobot_lidea.policy.dense_encoder import DenseImageEncoder, build_dinov3
from lerobot_lidea.policy.encoder_routing import EmbodimentRoutedEncoder
from lerobot_lidea.policy.modeling_lidea import mixing_weights
from lerobot_lidea.policy.position_encoding import SparsePositionalEncoding
from lerobot_lidea.policy.spatial_aligner import interpolate_patch_features, patch_centres
from lerobot_lidea.policy.transformer import ReadoutTransformer

TINY_VIT = {"hidden_size": 32, "num_hidden_layers": 1, "num_attention_heads": 2, "intermediate_size": 64}


def _random_tcp(batch: int, steps: int, generator: torch.Generator) -> torch.Tensor:
    xyz = torch.rand(batch, steps, 3, generator=generator) * torch.tensor([1.2, 1.4, 0.9]) + torch.tensor(
        [0, -0.7, 0]
    )
    R = torch.linalg.qr(torch.randn(batch, steps, 3, 3, generator=generator))[0]
    R = R * torch.linalg.det(R)[..., None, None].sign()
    width = torch.rand(batch, steps, 1, generator=generator) * 0.085
    return torch.cat([xyz, matrix_to_rot6d(R), width], dim=-1)


def test_action_normalisation_maps_the_range_to_unit_interval_and_round_trips():
    normalizer = ActionNormalizer((-0.3, -1.0, -0.35), (1.5, 1.0, 1.2), width_max=0.1)
    action = _random_tcp(4, 20, torch.Generator().manual_seed(0))
    torch.testing.assert_close(
        normalizer.unnormalize(normalizer.normalize(action)), action, atol=1e-6, rtol=0
    )
    corners = torch.tensor(
        [[-0.3, -1.0, -0.35, 1, 0, 0, 0, 1, 0, 0.0], [1.5, 1.0, 1.2, 1, 0, 0, 0, 1, 0, 0.1]]
    )
    expected = torch.tensor([[-1.0, -1, -1, 1, 0, 0, 0, 1, 0, -1], [1, 1, 1, 1, 0, 0, 0, 1, 0, 1]])
    torch.testing.assert_close(normalizer.normalize(corners), expected)
    with pytest.raises(ValueError, match="10"):
        normalizer.normalize(torch.zeros(3, 9))


def test_augmentation_moves_cloud_and_actions_as_one_rigid_body():
    generator = torch.Generator().manual_seed(1)
    actions = _random_tcp(3, 5, generator)
    centroids = torch.rand(3, 3, generator=generator)
    T = random_rigid_transforms(centroids, max_translation=0.2, max_rotation_deg=30.0, generator=generator)
    R = T[:, :3, :3]
    torch.testing.assert_close(R @ R.transpose(1, 2), torch.eye(3).expand(3, 3, 3), atol=1e-6, rtol=0)
    angle = torch.acos(((R.diagonal(dim1=1, dim2=2).sum(-1) - 1) / 2).clamp(-1, 1))
    assert bool((angle > 0).all()) and bool((angle <= math.radians(30) * math.sqrt(3) + 1e-6).all())
    # a point rigidly attached to each TCP (5 cm along its approach axis) follows the transformed pose
    attached = actions[..., :3] + 0.05 * rot6d_to_matrix(actions[..., 3:9])[..., :, 2]
    moved = transform_tcp_vectors(T, actions)
    attached_after = moved[..., :3] + 0.05 * rot6d_to_matrix(moved[..., 3:9])[..., :, 2]
    torch.testing.assert_close(transform_points(T, attached), attached_after, atol=1e-5, rtol=0)
    torch.testing.assert_close(moved[..., 9], actions[..., 9])
    # the rotation is about the centroid: it only moves by the translation
    shift = transform_points(T, centroids[:, None]) - centroids[:, None]
    assert bool((shift.abs() <= 0.2 + 1e-6).all())


def test_augmentation_rotation_is_rz_ry_rx_of_angles_about_x_y_z():
    centroids = torch.zeros(64, 3, dtype=torch.float64)
    T = random_rigid_transforms(centroids, 0.0, 30.0, generator=torch.Generator().manual_seed(2))
    # the angles are the generator's first (B, 3) draw
    draw = torch.rand(64, 3, generator=torch.Generator().manual_seed(2), dtype=torch.float64)
    angles = (draw * 2 - 1) * math.radians(30.0)
    expected = Rotation.from_euler("xyz", angles.numpy()).as_matrix()  # extrinsic x, y, z = Rz @ Ry @ Rx
    torch.testing.assert_close(T[:, :3, :3], torch.from_numpy(expected), atol=1e-12, rtol=0)


def test_position_encoding_splits_512_into_170_170_172_and_separates_positions():
    encoding = SparsePositionalEncoding(512)
    assert encoding.axis_dims == (170, 170, 172)
    codes = encoding(torch.tensor([[0, 0, 0], [32, 0, 0], [0, 0, 32]]))
    assert codes.shape == (3, 512)
    assert not torch.allclose(codes[0], codes[1]) and torch.allclose(codes[0, 170:], codes[1, 170:])
    assert torch.allclose(codes[0, :340], codes[2, :340]) and not torch.allclose(
        codes[0, 340:], codes[2, 340:]
    )


def test_patch_centres_back_project_each_patch_mean_into_the_base_frame():
    depth = torch.full((1, 1, 4, 8), 2.0)
    depth[0, 0, :, :4] = 0.0  # left patch has no depth
    K = torch.tensor([[[4.0, 0, 4], [0, 4.0, 2], [0, 0, 1]]])
    T_base_cam = torch.eye(4)[None].clone()
    T_base_cam[0, :3, 3] = torch.tensor([1.0, 0.0, 0.5])
    centres, valid = patch_centres(depth, K, T_base_cam, (1, 2))
    assert valid.tolist() == [[False, True]]
    # right patch: pixel centres (integer coordinates) u in 4..7 (mean 5.5), v in 0..3 (mean 1.5), z = 2
    torch.testing.assert_close(centres[0, 1], torch.tensor([1.0 + (5.5 - 4) * 2 / 4, (1.5 - 2) * 2 / 4, 2.5]))


def test_interpolation_weights_the_three_nearest_patches_by_inverse_distance():
    sources = torch.tensor([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [10, 10, 10]])
    features = torch.tensor([[1.0], [2.0], [3.0], [100.0]])
    at_source = interpolate_patch_features(sources[:1], sources, features)
    torch.testing.assert_close(at_source, features[:1], atol=1e-4, rtol=0)
    target = torch.tensor([[0.5, 0.5, 0.0]])
    d = torch.tensor([math.sqrt(0.5)] * 3)
    expected = ((1 / d) * features[:3, 0]).sum() / (1 / d).sum()
    torch.testing.assert_close(interpolate_patch_features(target, sources, features)[0, 0], expected)


def test_readout_transformer_matches_rise2_full_masked_cross_attention():
    torch.manual_seed(0)
    transformer = ReadoutTransformer(
        dim=16, num_heads=2, num_layers=2, dim_feedforward=32, dropout=0.0
    ).eval()
    tokens, positions = torch.randn(2, 5, 16), torch.randn(2, 5, 16)
    padding = torch.tensor([[False] * 5, [False, False, False, True, True]])
    readout = transformer(tokens, positions, padding)
    # RISE-2: tgt = [tokens, zero readout], memory fixed at layer 0, token rows blocked from the readout
    # column
    values = torch.cat([tokens, torch.zeros(2, 1, 16)], 1)
    keys = values + torch.cat([positions, transformer.readout_position.weight.expand(2, 1, 16)], 1)
    key_mask = torch.cat([padding, torch.zeros(2, 1, dtype=torch.bool)], 1)
    attn_mask = torch.zeros(6, 6, dtype=torch.bool)
    attn_mask[:5, 5] = True
    tgt = values
    for layer in transformer.layers:
        attended = layer.attention(tgt, keys, values, key_padding_mask=key_mask, attn_mask=attn_mask)[0]
        tgt = layer.norm1(tgt + attended)
        tgt = layer.norm2(tgt + layer.feedforward(tgt))
    torch.testing.assert_close(readout, transformer.norm(tgt)[:, -1], atol=1e-5, rtol=0)
    # padded tokens do not matter
    tokens_changed = tokens.clone()
    tokens_changed[1, 3:] = 1e3
    torch.testing.assert_close(transformer(tokens_changed, positions, padding), readout)


def test_readout_value_positions_put_the_position_codes_in_the_values():
    torch.manual_seed(0)
    with_positions = ReadoutTransformer(16, 2, 2, 32, 0.0, value_positions=True).eval()
    plain = ReadoutTransformer(16, 2, 2, 32, 0.0).eval()
    plain.load_state_dict(with_positions.state_dict())
    tokens, positions = torch.randn(2, 5, 16), torch.randn(2, 5, 16)
    padding = torch.tensor([[False] * 5, [False, False, False, True, True]])
    # keys tokens + positions either way; values tokens + positions only with value_positions
    expected = plain(tokens + positions, torch.zeros_like(positions), padding)
    torch.testing.assert_close(with_positions(tokens, positions, padding), expected, atol=1e-6, rtol=0)
    assert (plain(tokens, positions, padding) - expected).abs().max() > 1e-3


def test_token_centroids_are_the_mean_voxel_centre_of_each_token_cell():
    from lerobot_lidea.policy.modeling_lidea import token_centroids
    from lerobot_lidea.policy.sparse import scene_encoder, sparse_quantize

    generator = torch.Generator().manual_seed(0)
    points = torch.rand(400, 3, generator=generator) * 0.5 - 0.25
    batch_index = torch.randint(0, 3, (400,), generator=generator)
    voxels = sparse_quantize(points, batch_index, 0.01, 3)
    encoder = scene_encoder(3, 8, (8, 8), (4, 2))
    scene = encoder(voxels)
    centroids = token_centroids(voxels, scene)
    cells: dict[tuple[int, ...], list[torch.Tensor]] = {}
    for row in voxels.coords:
        cell = (int(row[0]), *[int(c) // scene.stride * scene.stride for c in row[1:]])
        cells.setdefault(cell, []).append(row[1:].float() + 0.5)
    assert len(cells) == len(scene.coords)
    for coords, centroid in zip(scene.coords, centroids, strict=True):
        expected = torch.stack(cells[tuple(int(c) for c in coords)]).mean(0)
        torch.testing.assert_close(centroid, expected)
        assert (centroid >= coords[1:]).all() and (centroid < coords[1:] + scene.stride).all()


def _tiny_encoder(seed: int) -> DenseImageEncoder:
    config = {**TINY_VIT, "num_register_tokens": 4, "patch_size": 16}
    return DenseImageEncoder(build_dinov3("random-init", config, seed=seed), image_size=(32, 48))


def test_dense_encoder_returns_patch_tokens_after_cls_and_registers():
    encoder = _tiny_encoder(seed=0)
    rgb = torch.rand(2, 3, 40, 60)
    features = encoder(rgb)
    assert features.shape == (2, 32, 2, 3)
    # Distillation's input pipeline: bicubic, antialiased, clamped, ImageNet-normalised.
    resized = TF.resize(rgb, [32, 48], InterpolationMode.BICUBIC, antialias=True).clamp(0, 1)
    normalised = TF.normalize(resized, [0.485, 0.456, 0.406], [0.229, 0.224, 0.225])
    hidden = encoder.model(pixel_values=normalised).last_hidden_state
    assert hidden.shape[1] == 1 + 4 + 6
    torch.testing.assert_close(features.flatten(2).transpose(1, 2), hidden[:, 5:])
    assert encoder.train().model.training is False
    assert not any(p.requires_grad for p in encoder.parameters())


def test_tiny_random_backbone_is_reproducible_from_its_seed():
    a, b, c = (build_dinov3("random-init", TINY_VIT, seed=s) for s in (3, 3, 4))
    assert isinstance(a, DINOv3ViTModel) and a.config.pos_embed_rescale is None
    assert isinstance(a.config, DINOv3ViTConfig)
    weights = [m.embeddings.patch_embeddings.weight for m in (a, b, c)]
    assert torch.equal(weights[0], weights[1]) and not torch.equal(weights[0], weights[2])


def test_mixed_batches_route_human_samples_to_e_h_and_robot_samples_to_e_r():
    robot_encoder, human_encoder = _tiny_encoder(seed=0), _tiny_encoder(seed=1)
    routed = EmbodimentRoutedEncoder(robot_encoder, human_encoder)
    rgb = torch.rand(4, 3, 32, 48)
    embodiment = torch.tensor([[0.0], [1.0], [1.0], [0.0]])
    features = routed(rgb, embodiment)
    torch.testing.assert_close(features[[0, 3]], robot_encoder(rgb[[0, 3]]))
    torch.testing.assert_close(features[[1, 2]], human_encoder(rgb[[1, 2]]))
    assert not torch.allclose(features[0], human_encoder(rgb[:1])[0])
    with pytest.raises(ValueError, match="0 \\(robot\\) or 1 \\(human\\)"):
        routed(rgb, torch.tensor([0.0, 2.0, 1.0, 0.0]))


def test_mixing_weights_give_humans_the_configured_share_of_the_loss():
    embodiment = torch.tensor([1, 0, 0, 0, 0, 1, 0, 0])
    weights = mixing_weights(embodiment, human_ratio=0.25)
    assert weights.mean().item() == pytest.approx(1.0)
    assert (weights[embodiment == 1].sum() / weights.sum()).item() == pytest.approx(0.25)
    assert torch.equal(mixing_weights(embodiment, None), torch.ones(8))
    assert torch.equal(mixing_weights(torch.zeros(3, dtype=torch.long), 0.9), torch.ones(3))


@pytest.mark.parametrize(
    ("mode", "expected"),
    [
        ("new", 10.0),
        ("old", 2.0),
        ("avg", 6.0),
        ("hato", (10 + 0.5 * 2) / 1.5),
        ("act", (10 + math.exp(-0.5) * 2) / (1 + math.exp(-0.5))),
    ],
)
def test_chunk_ensembler_combines_overlapping_chunks(mode, expected):
    ensembler = ChunkEnsembler(mode, chunk_size=4, replan_interval=2, act_decay=0.5)
    actions = []
    for step in range(4):
        if ensembler.needs_chunk:  # steps 0 and 2: chunks [0, 1, 2, 3] and [10, 11, 12, 13]
            ensembler.add(torch.arange(4.0).view(1, 4, 1) + 5 * step)
        actions.append(ensembler.pop_action().item())
    assert actions[:2] == [0.0, 1.0]  # only the first chunk covers steps 0 and 1
    assert actions[2] == pytest.approx(expected)  # step 2: first chunk says 2, second says 10
    ensembler.reset()
    with pytest.raises(RuntimeError, match="add"):
        ensembler.pop_action()


@pytest.mark.parametrize("film_scale", [True, False])
def test_sampling_unet_path_equals_the_lerobot_unet_forward_at_every_ddim_step(film_scale):
    """``denoise`` (FiLM embeddings precomputed for the whole chunk) must stay LeRobot's U-Net ``forward``."""
    from types import SimpleNamespace

    from lerobot.policies.diffusion.modeling_diffusion import DiffusionConditionalUnet1d

    from lerobot_lidea.policy.diffusion_head import denoise, film_embeddings

    config = SimpleNamespace(
        action_feature=SimpleNamespace(shape=(10,)),
        down_dims=(16, 32),
        kernel_size=5,
        n_groups=4,
        diffusion_step_embed_dim=8,
        use_film_scale_modulation=film_scale,
        gradient_checkpointing=False,
    )
    torch.manual_seed(0)
    unet = DiffusionConditionalUnet1d(config, global_cond_dim=12).eval()
    cond, sample = torch.randn(3, 12), torch.randn(3, 16, 10)
    timesteps = torch.tensor([95, 60, 30, 0])
    films = film_embeddings(unet, cond, timesteps)
    with torch.no_grad():
        for i, t in enumerate(timesteps):
            expected = unet(sample, torch.full((3,), int(t)), global_cond=cond)
            torch.testing.assert_close(denoise(unet, sample, [film[i] for film in films]), expected)
