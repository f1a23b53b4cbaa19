# Copyright 2026 The brightvo authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
The BrightVO network: brightness estimator, brightness-guided ViT encoder, pose decoder.

The encoder is a plain ViT composed the way timm composes it (and named like timm, so a
timm/DeiT state dict loads as is); the BrightVO parts are added around it and initialised
so that at step 0 the network computes exactly what the pretrained ViT computes:
the enhancement map L starts at 0 (I_br = I), the value gates 𝒱 at 1 and the attention
scale α at 1/sqrt(d). Inputs are images in [0, 1]; the model normalises them itself, so
the statistics travel inside the checkpoint with the weights they belong to.
"""

import torch
from torch import nn
import torch.nn.functional as F  # noqa: N812 (the conventional name)


def _fp32(x):
    """Run the caller's block in float32 even under autocast."""
    return torch.autocast(device_type=x.device.type, enabled=False)


class DropPath(nn.Module):
    """Stochastic depth: drop a residual branch per sample while training."""

    def __init__(self, p):
        super().__init__()
        self.p = p

    def forward(self, x):
        if not self.training or self.p == 0.0:
            return x
        keep = 1.0 - self.p
        mask = x.new_empty((x.shape[0],) + (1,) * (x.ndim - 1)).bernoulli_(keep)
        return x * mask / keep


class Mlp(nn.Module):
    """Two linear layers with a GELU between them (timm naming: fc1, fc2)."""

    def __init__(self, dim, hidden):
        super().__init__()
        self.fc1 = nn.Linear(dim, hidden)
        self.act = nn.GELU()
        self.fc2 = nn.Linear(hidden, dim)

    def forward(self, x):
        return self.fc2(self.act(self.fc1(x)))


class PatchEmbed(nn.Module):
    """Non-overlapping patches -> tokens, always in float32."""

    def __init__(self, in_channels, dim, patch):
        super().__init__()
        self.proj = nn.Conv2d(in_channels, dim, kernel_size=patch, stride=patch)

    def forward(self, x):
        # On AMX CPUs a bf16 convolution with an even input-channel count >= 4 (the 6-channel
        # early-fusion embedding) returns wrong values (oneDNN); fp32 here costs nothing.
        with _fp32(x):
            x = self.proj(x.float())
        return x.flatten(2).transpose(1, 2)


class Attention(nn.Module):
    """
    Multi-head self-attention with brightness-gated values: (V ⊙ 𝒱) softmax(α Q K^T).

    α is learnable per head and starts at 1/sqrt(head dim); ``value_gate`` (𝒱, one value
    per token and channel) is None for the plain ViT, which equals a gate of ones.
    """

    def __init__(self, dim, heads):
        super().__init__()
        self.heads = heads
        self.qkv = nn.Linear(dim, 3 * dim)
        self.proj = nn.Linear(dim, dim)
        self.alpha = nn.Parameter(torch.full((heads,), (dim // heads) ** -0.5))

    def forward(self, x, value_gate=None):
        b, n, c = x.shape
        q, k, v = self.qkv(x).reshape(b, n, 3, self.heads, c // self.heads).permute(
            2, 0, 3, 1, 4).unbind(0)
        if value_gate is not None:
            v = v * value_gate.reshape(b, n, self.heads, -1).transpose(1, 2).to(v.dtype)
        q = q * self.alpha.view(1, -1, 1, 1).to(q.dtype)
        x = F.scaled_dot_product_attention(q, k, v, scale=1.0)
        return self.proj(x.transpose(1, 2).reshape(b, n, c))


class Block(nn.Module):
    """Pre-norm transformer block (timm naming: norm1, attn, norm2, mlp)."""

    def __init__(self, dim, heads, mlp_ratio, drop_path, eps):
        super().__init__()
        self.norm1 = nn.LayerNorm(dim, eps=eps)
        self.attn = Attention(dim, heads)
        self.norm2 = nn.LayerNorm(dim, eps=eps)
        self.mlp = Mlp(dim, int(dim * mlp_ratio))
        self.drop_path = DropPath(drop_path)

    def forward(self, x, value_gate=None):
        x = x + self.drop_path(self.attn(self.norm1(x), value_gate))
        return x + self.drop_path(self.mlp(self.norm2(x)))


class VitEncoder(nn.Module):
    """A ViT without a classifier head: images -> normalised tokens (class token first)."""

    def __init__(self, config, in_channels):
        super().__init__()
        rows, cols = config.grid
        self.patch_embed = PatchEmbed(in_channels, config.dim, config.patch)
        self.cls_token = nn.Parameter(torch.zeros(1, 1, config.dim))
        self.pos_embed = nn.Parameter(torch.zeros(1, 1 + rows * cols, config.dim))
        rates = torch.linspace(0.0, config.drop_path, config.depth).tolist()
        self.blocks = nn.ModuleList(Block(config.dim, config.heads, config.mlp_ratio, rate,
                                          config.norm_eps) for rate in rates)
        self.norm = nn.LayerNorm(config.dim, eps=config.norm_eps)
        nn.init.trunc_normal_(self.pos_embed, std=0.02)
        nn.init.trunc_normal_(self.cls_token, std=0.02)
        self.apply(_init_vit_weights)

    def embed(self, images):
        """Patch tokens of normalised images, with their position embedding."""
        return self.patch_embed(images) + self.pos_embed[:, 1:]

    def forward_tokens(self, tokens, value_gates=None):
        """Run the blocks on patch tokens; ``value_gates[i]`` gates layer i's values."""
        cls = (self.cls_token + self.pos_embed[:, :1]).expand(tokens.shape[0], -1, -1)
        x = torch.cat([cls, tokens], dim=1)
        for i, block in enumerate(self.blocks):
            # each layer consumes the previous layer's output (the reference code did not)
            x = block(x, None if value_gates is None else value_gates[i])
        return self.norm(x)

    def forward(self, images):
        """Plain ViT features of normalised images (what a timm / HF ViT computes)."""
        return self.forward_tokens(self.embed(images))


def _init_vit_weights(module):
    if isinstance(module, nn.Linear):
        nn.init.trunc_normal_(module.weight, std=0.02)
        nn.init.zeros_(module.bias)
    elif isinstance(module, nn.LayerNorm):
        nn.init.ones_(module.weight)
        nn.init.zeros_(module.bias)


class BrightnessEstimator(nn.Module):
    """
    Illumination estimator (a light Retinexformer one): image -> (F_br, I_br).

    L_p (the per-pixel channel mean) joins the image; a 1x1 conv, a 9x9 depth-wise conv
    (the features F_br) and a 1x1 conv give the illumination map L, and I_br = I + I * L.
    The last conv starts at zero, so I_br = I until training says otherwise. It works on the
    image downsampled by ``stride`` (F_br stays at that resolution; L is upsampled
    bilinearly before it brightens the full-resolution image).
    """

    def __init__(self, channels, stride=1):
        super().__init__()
        self.stride = stride
        self.conv_in = nn.Conv2d(4, channels, kernel_size=1)
        self.depthwise = nn.Conv2d(channels, channels, kernel_size=9, padding=4, groups=channels)
        self.conv_out = nn.Conv2d(channels, 3, kernel_size=1)
        nn.init.zeros_(self.conv_out.weight)
        nn.init.zeros_(self.conv_out.bias)

    def forward(self, image):
        # fp32 for the same oneDNN bf16 convolution defect as the patch embedding (4 inputs)
        with _fp32(image):
            image = image.float()
            small = F.avg_pool2d(image, self.stride) if self.stride > 1 else image
            mean = small.mean(dim=1, keepdim=True)
            features = self.depthwise(self.conv_in(torch.cat([small, mean], dim=1)))
            illumination = self.conv_out(features)
            if self.stride > 1:
                illumination = F.interpolate(illumination, size=image.shape[-2:],
                                             mode='bilinear', align_corners=False)
            enhanced = image + image * illumination
        return features, enhanced


class PoseDecoder(nn.Module):
    """
    LayerNorm -> MLP -> DropPath -> Linear(dim -> 6), plus a log-variance head (6).

    The MLP branch is residual: DropPath only makes sense on a branch that can be dropped.
    Outputs are in normalised target units (see ``BrightVONet.denormalise``).
    """

    def __init__(self, dim, mlp_ratio, drop_path):
        super().__init__()
        self.norm = nn.LayerNorm(dim, eps=1e-6)
        self.mlp = Mlp(dim, int(dim * mlp_ratio))
        self.drop_path = DropPath(drop_path)
        self.pose = nn.Linear(dim, 6)
        self.log_var = nn.Linear(dim, 6)
        self.apply(_init_vit_weights)

    def forward(self, x):
        # fp32: a 6-value head in bf16 keeps 3 significant digits (4 mm in a metre); it costs
        # nothing next to the encoder
        with _fp32(x):
            x = x.float()
            h = x + self.drop_path(self.mlp(self.norm(x)))
            # bounded so one confident outlier cannot blow up the NLL (variance within e^+-8)
            return self.pose(h), self.log_var(h).clamp(-8.0, 8.0)


class BrightVONet(nn.Module):
    """
    Frame pair (previous, current) in [0, 1] -> T_cprev_ccur as [t (m), rotation vector (rad)].

    ``forward`` returns (mean, log variance) in normalised units, what training needs;
    ``denormalise`` turns them into metres / radians and variances.
    """

    def __init__(self, config):
        super().__init__()
        self.config = config
        early = config.fusion == 'early'
        self.brightness = BrightnessEstimator(config.brightness_channels,
                                              config.brightness_stride)
        self.encoder = VitEncoder(config, in_channels=6 if early else 3)
        gate_in = config.brightness_channels * (2 if early else 1)
        # one projection for all layers at once: brightness tokens -> 𝒱 of every layer
        self.brightness_gate = nn.Linear(gate_in, config.depth * config.dim)
        nn.init.zeros_(self.brightness_gate.weight)
        nn.init.ones_(self.brightness_gate.bias)
        if not early:
            # tells the two frames' tokens apart; without it joint attention has no time order
            self.temporal_embed = nn.Parameter(torch.zeros(1, 2, config.dim))
            nn.init.trunc_normal_(self.temporal_embed, std=0.02)
        self.decoder = PoseDecoder(config.dim, config.mlp_ratio, config.drop_path)
        self.register_buffer('pixel_mean', torch.tensor(config.pixel_mean).view(1, 3, 1, 1))
        self.register_buffer('pixel_std', torch.tensor(config.pixel_std).view(1, 3, 1, 1))
        self.register_buffer('target_mean', torch.zeros(6))
        self.register_buffer('target_std', torch.ones(6))
        # per-axis factor on the predicted variances, fitted on held-out data after training
        # (``calibrate_variances``): NLL training alone leaves a network over-confident on
        # drives it has not seen, and the smoother believes whatever variance it is given
        self.register_buffer('variance_scale', torch.ones(6))

    def set_target_statistics(self, mean, std):
        """Store the training set's target mean / std (they travel in the checkpoint)."""
        self.target_mean.copy_(torch.as_tensor(mean, dtype=torch.float32))
        self.target_std.copy_(torch.as_tensor(std, dtype=torch.float32).clamp_min(1e-6))

    def calibrate_variances(self, scale):
        """Store the per-axis variance factor (held-out mean of error^2 / variance)."""
        self.variance_scale.copy_(torch.as_tensor(scale, dtype=torch.float32).clamp(1e-6, 1e6))

    def encode(self, previous, current, brightness=True):
        """Return the encoder tokens of a pair; ``brightness=False`` takes the plain ViT path."""
        if brightness:
            f_prev, previous = self.brightness(previous)
            f_cur, current = self.brightness(current)
        previous = (previous - self.pixel_mean) / self.pixel_std
        current = (current - self.pixel_mean) / self.pixel_std
        if self.config.fusion == 'early':
            tokens = self.encoder.embed(torch.cat([previous, current], dim=1))
        else:
            tokens = torch.cat([self.encoder.embed(previous) + self.temporal_embed[:, :1],
                                self.encoder.embed(current) + self.temporal_embed[:, 1:]], dim=1)
        gates = self._value_gates(f_prev, f_cur) if brightness else None
        return self.encoder.forward_tokens(tokens, gates)

    def _value_gates(self, f_prev, f_cur):
        """Brightness features pooled to the patch grid -> 𝒱 for each layer (class token: 1)."""
        cell = self.config.patch // self.config.brightness_stride  # one patch in F_br pixels
        pooled = [F.avg_pool2d(f, cell).flatten(2).transpose(1, 2) for f in (f_prev, f_cur)]
        tokens = torch.cat(pooled, dim=2 if self.config.fusion == 'early' else 1)
        gates = self.brightness_gate(tokens).unflatten(-1, (self.config.depth, self.config.dim))
        gates = torch.cat([gates.new_ones(gates.shape[0], 1, *gates.shape[2:]), gates], dim=1)
        return gates.unbind(dim=2)

    def forward(self, previous, current):
        tokens = self.encode(previous, current)
        return self.decoder(tokens[:, 0])

    def denormalise(self, mean, log_var):
        """Normalised outputs -> (pose [t, rotvec] in m / rad, variances in m^2 / rad^2)."""
        pose = mean.float() * self.target_std + self.target_mean
        variance = torch.exp(log_var.float()) * self.target_std ** 2 * self.variance_scale
        return pose, variance
