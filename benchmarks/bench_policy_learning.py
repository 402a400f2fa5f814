"""How fast a policy configuration learns: replay error on training frames after N updates (docs/policy.md).

    python benchmarks/bench_policy_learning.py --root=<demo dataset> --repo_id=local/stack20 --steps=300 \\
        -- --policy.prediction_type=sample --policy.state_condition=true

Every frame goes through the policy's pre-processor once (hybrid cloud + dense features, kept in memory), then
the model alone trains on random batches (AdamW, the preset's learning rate, no schedule), so configurations
can be compared at a fraction of ``lerobot-train``'s cost. Reported: the mean distance between the first
action of the sampled chunk and the recorded action on fixed training frames; the per-axis x0 error of
the head at several diffusion steps (a head that ignores its input has the same xyz error at every step);
and the **scene error**: on the first frame of every episode (the arm at its home pose, so only the scene
says where to go) the distance between the chunk's action ``--scene_horizon`` steps ahead and the recorded
one, beside the error of always predicting the mean recorded action. A policy that copies its state, or
whose scene encoding carries no object positions, scores no better than the mean there.
``--frames_cache`` keeps the pre-processed frames in a file for the next configuration with the same
pre-processing (checked; a different one is an error).
Anything after ``--`` is a ``lerobot-train`` flag applied on top of ``--config_path``.
"""

from __future__ import annotations

import time

import torch
from lerobot.datasets.factory import make_dataset
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot.utils.constants import ACTION
from train_config import dataset_parser, model_input_keys, preprocessed_frames, train_config

import lerobot_policy_lidea  # noqa: F401
from lerobot_lidea.dataset import contract


def main() -> None:
    parser = dataset_parser(__doc__.splitlines()[0], frames_cache=True)
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--batch_size", type=int, default=16)
    parser.add_argument("--replay_frames", type=int, default=24)
    parser.add_argument("--scene_horizon", type=int, default=10)
    args, overrides = parser.parse_known_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    cfg = train_config(args, overrides, "--policy.color_jitter_p=0")
    dataset = make_dataset(cfg)
    policy = make_policy(cfg.policy, ds_meta=dataset.meta)
    preprocessor, _ = make_pre_post_processors(cfg.policy, dataset_stats=dataset.meta.stats)
    keys = model_input_keys(cfg.policy)
    frames = preprocessed_frames(args, dataset, preprocessor, keys)
    episode_starts = frames.pop("frame_index") == 0
    num_frames = len(frames[ACTION])

    optimizer = torch.optim.AdamW(policy.parameters(), lr=cfg.policy.optimizer_lr)
    start = time.perf_counter()
    for step in range(1, args.steps + 1):
        rows = torch.randint(0, num_frames, (args.batch_size,))
        loss, _ = policy.forward({key: value[rows] for key, value in frames.items()})
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        if step % 50 == 0:
            print(f"step {step}: loss {loss.item():.4f} ({(time.perf_counter() - start) / step:.2f} s/step)")

    generator = torch.Generator().manual_seed(1)
    rows = torch.randint(0, num_frames, (args.replay_frames,), generator=generator)
    batch = {key: frames[key][rows] for key in keys}
    recorded = frames[ACTION][rows]
    policy.eval()
    with torch.no_grad():
        chunk = policy.model.generate_actions(batch, noise=torch.randn(recorded.shape, generator=generator))
        error = (chunk[:, 0, :3] - recorded[:, 0, :3]).norm(dim=-1).mean()
        print(f"replay: first action {error:.3f} m from the recorded one (mean over {len(rows)} frames)")
        geometry = policy.model.observation_geometry(batch)
        state = batch[contract.STATE_KEY].float()
        condition, origin, _ = policy.model.encode_condition(batch, *geometry, state)
        head = policy.model.head
        clean = policy.model.normalized_target(recorded, origin)
        for t in (5, 30, 60, 90, 99):
            timesteps = torch.full((len(rows),), t)
            noisy = head.scheduler.add_noise(clean, torch.randn(clean.shape, generator=generator), timesteps)
            predicted = head.unet(noisy, timesteps, global_cond=condition)
            if head.scheduler.config.prediction_type == "epsilon":
                alpha = head.scheduler.alphas_cumprod[t]
                predicted = (noisy - (1 - alpha).sqrt() * predicted) / alpha.sqrt()
            per_axis = ((predicted - clean) ** 2).mean(dim=(0, 1))
            xyz = per_axis[:3].numpy().round(4)
            print(f"t={t}: normalised x0 squared error xyz {xyz}, width {per_axis[9]:.4f}")

        starts = episode_starts.nonzero().squeeze(1)
        batch = {key: frames[key][starts] for key in keys}
        recorded = frames[ACTION][starts][:, args.scene_horizon, :3]
        noise = torch.randn((len(starts), *frames[ACTION].shape[1:]), generator=generator)
        predicted = policy.model.generate_actions(batch, noise=noise)[:, args.scene_horizon, :3]
        error = (predicted - recorded).norm(dim=-1).mean()
        baseline = (recorded - recorded.mean(0)).norm(dim=-1).mean()
        print(
            f"scene error: action {args.scene_horizon} steps ahead at the {len(starts)} episode starts "
            f"{error:.3f} m (always predicting the mean: {baseline:.3f} m)"
        )


if __name__ == "__main__":
    main()
