"""Does the policy's scene path learn *where the target object is*, or memorise its training scenes?

    python benchmarks/bench_scene_localisation.py --root=<stack demos> --repo_id=local/stack50 \\
        --frames_cache=/tmp/frames.pt --translation_m 0 0.1 0.2 -- --policy.gripper_point_spacing=0.03

The policy's encoder (voxels → sparse cloud encoder; optionally + aligner + scene encoder + readout) feeds a
small MLP trained to regress the centroid of the object's points (found by colour in the pre-processed cloud:
by default the `stack` task's blue block), in the base frame, on the first 80 % of the episodes; the error is
measured on the other episodes' frames (eval mode) beside the error of predicting the training mean. Each
``--translation_m`` value trains a fresh encoder with the cloud, patch centres and target shifted by a random
horizontal translation of up to that many metres per sample (the policy's augmentation, translation part).
An encoder that memorises the training scenes has a falling training error and a held-out error at the mean.
Anything after ``--`` is a ``lerobot-train`` flag applied on top of ``--config_path``.
"""

from __future__ import annotations

import time

import torch
from lerobot.datasets.factory import make_dataset
from lerobot.policies.factory import make_policy, make_pre_post_processors
from torch import Tensor, nn
from train_config import dataset_parser, model_input_keys, preprocessed_frames, train_config

import lerobot_policy_lidea  # noqa: F401
from lerobot_lidea.dataset import contract
from lerobot_lidea.policy.dense_features_step import dense_features_key
from lerobot_lidea.policy.modeling_lidea import LideaModel
from lerobot_lidea.policy.sparse import SparseVoxels

PATHS = ("cloud_encoder", "scene_encoder", "readout")


def object_centroids(frames: dict[str, Tensor], dominant: int, margin: float) -> tuple[Tensor, Tensor]:
    """(N, 3) centroid of the cloud points whose RGB channel ``dominant`` exceeds both others by ``margin``,
    and (N,) whether a frame has at least 5 such points."""
    cloud, mask = frames[contract.POINTCLOUD_KEY], frames[contract.POINTCLOUD_MASK_KEY]
    rgb = cloud[..., 3:6]
    others = [c for c in range(3) if c != dominant]
    selected = mask & (rgb[..., dominant] > rgb[..., others].max(-1).values + margin)
    counts = selected.sum(1)
    centroids = (cloud[..., :3] * selected[..., None]).sum(1) / counts.clamp_min(1)[:, None]
    return centroids, counts >= 5


def pooled(voxels: SparseVoxels) -> Tensor:
    """(B, 2C) per-sample mean and max of the voxel features."""
    rows = []
    for b in range(voxels.batch_size):
        feats = voxels.feats[voxels.batch_index == b]
        rows.append(torch.cat([feats.mean(0), feats.max(0).values]))
    return torch.stack(rows)


class LocalisationProbe(nn.Module):
    def __init__(self, model: LideaModel, path: str):
        super().__init__()
        self.model, self.path = model, path
        cfg = model.config
        width = (
            cfg.hidden_dim
            if path == "readout"
            else 2 * (cfg.cloud_feature_dim if path == "cloud_encoder" else cfg.hidden_dim)
        )
        self.head = nn.Sequential(nn.Linear(width, 64), nn.ReLU(), nn.Linear(64, 3))

    def forward(self, batch: dict[str, Tensor], shift: Tensor) -> Tensor:
        model, cfg = self.model, self.model.config
        cloud, mask, centres, centres_valid = model.observation_geometry(batch)
        cloud, centres = cloud + shift[:, None], centres + shift[:, None]
        if self.path == "readout":
            readout, _ = model.encode(batch, cloud, mask, centres, centres_valid)
            return self.head(readout)
        encoded = model.cloud_encoder(model.voxelize(batch, cloud, mask))
        if self.path == "scene_encoder":
            dense = batch[dense_features_key(cfg.camera)].float()
            patches = model.image_projection(dense.flatten(2).transpose(1, 2))
            fused = model.aligner(encoded, patches, centres / cfg.voxel_size, centres_valid)
            encoded = model.scene_encoder(fused)
        return self.head(pooled(encoded))


def main() -> None:
    parser = dataset_parser(__doc__.splitlines()[0], frames_cache=True)
    parser.add_argument("--path", choices=PATHS, default="cloud_encoder")
    parser.add_argument("--translation_m", type=float, nargs="+", default=[0.0, 0.2])
    parser.add_argument("--steps", type=int, default=800)
    parser.add_argument("--batch_size", type=int, default=16)
    parser.add_argument("--held_out_share", type=float, default=0.2)
    parser.add_argument("--object_channel", type=int, default=2, help="dominant RGB channel (2 = blue)")
    args, overrides = parser.parse_known_args()
    torch.set_num_threads(1)
    cfg = train_config(args, overrides, "--policy.color_jitter_p=0")
    dataset = make_dataset(cfg)
    make_policy(cfg.policy, ds_meta=dataset.meta)  # fills the config's features, as lerobot-train does
    preprocessor, _ = make_pre_post_processors(cfg.policy, dataset_stats=dataset.meta.stats)
    keys = model_input_keys(cfg.policy)
    frames = preprocessed_frames(args, dataset, preprocessor, keys)
    episode = torch.cumsum((frames["frame_index"] == 0).long(), 0) - 1
    target, visible = object_centroids(frames, args.object_channel, margin=0.3)
    first_held_out = int(round((episode.max().item() + 1) * (1 - args.held_out_share)))
    train_rows = ((episode < first_held_out) & visible).nonzero().squeeze(1)
    test_rows = ((episode >= first_held_out) & visible).nonzero().squeeze(1)
    test_rows = test_rows[torch.randperm(len(test_rows), generator=torch.Generator().manual_seed(0))[:200]]
    mean = target[train_rows].mean(0)
    baseline = (target[test_rows] - mean).norm(dim=-1).mean()
    print(
        f"{len(train_rows)} training frames (episodes < {first_held_out}), {len(test_rows)} held-out frames; "
        f"predicting the mean: {baseline:.3f} m"
    )
    for translation in args.translation_m:
        torch.manual_seed(0)
        policy = make_policy(cfg.policy, ds_meta=dataset.meta)
        probe = LocalisationProbe(policy.model, args.path)
        optimizer = torch.optim.AdamW(probe.parameters(), lr=cfg.policy.optimizer_lr)
        start = time.perf_counter()
        for step in range(1, args.steps + 1):
            rows = train_rows[torch.randint(0, len(train_rows), (args.batch_size,))]
            shift = (torch.rand(len(rows), 3) * 2 - 1) * translation * torch.tensor([1.0, 1.0, 0.0])
            batch = {key: frames[key][rows] for key in keys}
            error = probe(batch, shift) + mean - (target[rows] + shift)
            loss = error.pow(2).sum(-1).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            if step % (args.steps // 4) == 0:
                probe.eval()
                with torch.no_grad():
                    batch = {key: frames[key][test_rows] for key in keys}
                    zero = torch.zeros(len(test_rows), 3)
                    held_out = (probe(batch, zero) + mean - target[test_rows]).norm(dim=-1).mean()
                probe.train()
                print(
                    f"translation ±{translation:.2f} m, step {step}: training {loss.sqrt():.3f} m, "
                    f"held-out {held_out:.3f} m ({time.perf_counter() - start:.0f} s)",
                    flush=True,
                )


if __name__ == "__main__":
    main()
