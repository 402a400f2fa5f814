"""Diffusion action head: LeRobot's ``DiffusionConditionalUnet1d`` (FiLM-conditioned on the readout) with
diffusers' ``DDIMScheduler`` for both training and sampling (RISE-2: 100 training timesteps, squared-cosine
betas, sample clipping, epsilon prediction, 20 "leading" inference steps, eta 0). Loss: plain MSE over the
whole chunk.

Sampling evaluates the same U-Net through ``denoise``: the FiLM embeddings of every residual block depend only
on the timestep and the condition, so they are computed once per chunk for all DDIM steps (one batched Linear
per block), and the per-step convolutions run as functional calls (no module dispatch); the outputs equal the
module's ``forward`` within float rounding.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from diffusers.schedulers.scheduling_ddim import DDIMScheduler
from lerobot.policies.diffusion.modeling_diffusion import (
    DiffusionConditionalResidualBlock1d,
    DiffusionConditionalUnet1d,
    DiffusionConv1dBlock,
)
from torch import Tensor, nn

from lerobot_lidea.policy.configuration_lidea import LideaConfig


def residual_blocks(unet: DiffusionConditionalUnet1d) -> list[DiffusionConditionalResidualBlock1d]:
    """The U-Net's FiLM-conditioned residual blocks in forward order (down, mid, up)."""
    down = [block for resnet, resnet2, _ in unet.down_modules for block in (resnet, resnet2)]
    up = [block for resnet, resnet2, _ in unet.up_modules for block in (resnet, resnet2)]
    return [*down, *unet.mid_modules, *up]


def film_embeddings(unet: DiffusionConditionalUnet1d, cond: Tensor, timesteps: Tensor) -> list[Tensor]:
    """Per residual block (forward order), its FiLM embedding (S, B, C, 1) at each of the S ``timesteps``
    for the (B, cond_dim) global condition."""
    num_steps, batch_size = len(timesteps), len(cond)
    steps = timesteps.to(cond.device).repeat_interleave(batch_size)
    feature = torch.cat([unet.diffusion_step_encoder(steps), cond.repeat(num_steps, 1)], dim=-1)
    return [block.cond_encoder(feature).view(num_steps, batch_size, -1, 1) for block in residual_blocks(unet)]


def _conv_block(block: DiffusionConv1dBlock, x: Tensor) -> Tensor:
    """Conv1d → GroupNorm → Mish, functionally."""
    conv, norm, _ = block.block
    x = F.conv1d(x, conv.weight, conv.bias, conv.stride, conv.padding)
    return F.mish(torch.group_norm(x, norm.num_groups, norm.weight, norm.bias, norm.eps))


def _residual_block(block: DiffusionConditionalResidualBlock1d, x: Tensor, film: Tensor) -> Tensor:
    """``DiffusionConditionalResidualBlock1d.forward`` with its FiLM embedding (B, C, 1) given."""
    out = _conv_block(block.conv1, x)
    if block.use_film_scale_modulation:
        out = film[:, : block.out_channels] * out + film[:, block.out_channels :]
    else:
        out = out + film
    out = _conv_block(block.conv2, out)
    residual = block.residual_conv
    return out + (x if isinstance(residual, nn.Identity) else F.conv1d(x, residual.weight, residual.bias))


def denoise(unet: DiffusionConditionalUnet1d, sample: Tensor, films: list[Tensor]) -> Tensor:
    """``unet(sample, t, global_cond)`` (B, T, A) for one timestep, given its per-block FiLM embeddings."""
    x = sample.transpose(1, 2)
    film = iter(films)
    skips = []
    for resnet, resnet2, downsample in unet.down_modules:
        x = _residual_block(resnet2, _residual_block(resnet, x, next(film)), next(film))
        skips.append(x)
        x = downsample(x)
    for block in unet.mid_modules:
        x = _residual_block(block, x, next(film))
    for resnet, resnet2, upsample in unet.up_modules:
        x = torch.cat((x, skips.pop()), dim=1)
        x = upsample(_residual_block(resnet2, _residual_block(resnet, x, next(film)), next(film)))
    return unet.final_conv(x).transpose(1, 2)


class DiffusionActionHead(nn.Module):
    def __init__(self, config: LideaConfig, cond_dim: int):
        super().__init__()
        self.unet = DiffusionConditionalUnet1d(config, global_cond_dim=cond_dim)
        self.scheduler = DDIMScheduler(
            num_train_timesteps=config.num_train_timesteps,
            beta_schedule=config.beta_schedule,
            clip_sample=config.clip_sample,
            set_alpha_to_one=True,
            steps_offset=0,
            prediction_type=config.prediction_type,
        )
        self.num_inference_steps = config.num_inference_steps
        self.horizon = config.chunk_size
        self.action_dim = config.action_feature.shape[0]

    def loss(self, actions: Tensor, cond: Tensor, generator: torch.Generator | None = None) -> Tensor:
        """(B, T, A) normalised actions, (B, C) condition → per-sample MSE (B,)."""
        noise = torch.randn(actions.shape, generator=generator, device=actions.device, dtype=actions.dtype)
        timesteps = torch.randint(
            0,
            self.scheduler.config.num_train_timesteps,
            (len(actions),),
            generator=generator,
            device=actions.device,
        )
        noisy = self.scheduler.add_noise(actions, noise, timesteps)
        prediction = self.unet(noisy, timesteps, global_cond=cond)
        target = noise if self.scheduler.config.prediction_type == "epsilon" else actions
        return F.mse_loss(prediction, target, reduction="none").mean(dim=(1, 2))

    @torch.no_grad()
    def sample(
        self, cond: Tensor, noise: Tensor | None = None, generator: torch.Generator | None = None
    ) -> Tensor:
        """DDIM sampling → (B, T, A) normalised actions."""
        shape = (len(cond), self.horizon, self.action_dim)
        sample = (
            torch.randn(shape, generator=generator, device=cond.device, dtype=cond.dtype)
            if noise is None
            else noise
        )
        self.scheduler.set_timesteps(self.num_inference_steps, device=cond.device)
        films = film_embeddings(self.unet, cond, self.scheduler.timesteps)
        for i, t in enumerate(self.scheduler.timesteps):
            model_output = denoise(self.unet, sample, [film[i] for film in films])
            sample = self.scheduler.step(model_output, t, sample, generator=generator).prev_sample
        return sample
