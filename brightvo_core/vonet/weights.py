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
Pretrained ViT backbones from a local file into the encoder, with an exact account.

Two layouts are read: timm / DeiT (``{'model': state}`` or a bare state dict, fused qkv) and
Hugging Face ``ViTModel`` / ``ViTForImageClassification`` (separate query / key / value, as
``google/vit-base-patch16-224`` ships it: safetensors or pytorch_model.bin). The encoder is
named like timm, so the Hugging Face names are mapped onto it. Nothing is downloaded.
"""

from dataclasses import dataclass
import json
import math
from pathlib import Path
import re

from brightvo_core.errors import ModelError
import torch
import torch.nn.functional as F  # noqa: N812 (the conventional name)

# Hugging Face per-layer names (hub files, and transformers >= 5 in memory) -> timm names
_HF_LAYER = {
    'layernorm_before': 'norm1', 'layernorm_after': 'norm2',
    'attention.output.dense': 'attn.proj', 'attention.o_proj': 'attn.proj',
    'intermediate.dense': 'mlp.fc1', 'output.dense': 'mlp.fc2',
    'mlp.fc1': 'mlp.fc1', 'mlp.fc2': 'mlp.fc2',
}
_HF_QKV = {'attention.attention.query': 0, 'attention.attention.key': 1,
           'attention.attention.value': 2, 'attention.q_proj': 0, 'attention.k_proj': 1,
           'attention.v_proj': 2}
_HF_TOP = {'embeddings.cls_token': 'cls_token', 'embeddings.position_embeddings': 'pos_embed',
           'embeddings.patch_embeddings.projection.weight': 'patch_embed.proj.weight',
           'embeddings.patch_embeddings.projection.bias': 'patch_embed.proj.bias',
           'layernorm.weight': 'norm.weight', 'layernorm.bias': 'norm.bias'}
_HF_LAYER_KEY = re.compile(r'^(?:encoder\.layer|layers)\.(\d+)\.(.+)\.(weight|bias)$')


@dataclass(frozen=True)
class LoadReport:
    """
    What loading a backbone did, key by key (encoder names, timm style).

    ``new``: model parameters no backbone file has (the BrightVO parts: they keep their
    identity initialisation); ``missing``: backbone parameters this file lacked (left random);
    ``unexpected``: file entries with no place in the encoder (classifier heads, pooler);
    ``adapted``: entries resampled or widened to fit, with how; ``notes``: other mismatches
    found (a config.json beside the file with another LayerNorm epsilon).
    """

    source: str
    layout: str
    loaded: tuple
    new: tuple
    missing: tuple
    unexpected: tuple
    adapted: tuple
    notes: tuple = ()

    def summary(self):
        lines = [f'{self.source} ({self.layout} layout): {len(self.loaded)} tensors loaded']
        for name in ('notes', 'adapted', 'missing', 'unexpected', 'new'):
            keys = getattr(self, name)
            if keys:
                lines.append(f'  {name} ({len(keys)}): {", ".join(keys)}')
        return '\n'.join(lines)


def read_state_dict(path):
    """Read a state dict from a local safetensors / torch file (never unpickling objects)."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f'{path}: no such weights file (weights are only read from local '
                         'files; nothing is downloaded)')
    try:
        if path.suffix == '.safetensors':
            from safetensors.torch import load_file
            state = load_file(str(path))
        else:
            state = torch.load(path, map_location='cpu', weights_only=True)
    except Exception as exc:  # noqa: BLE001 (each reader has its own error types)
        raise ModelError(f'{path}: not a readable weights file ({type(exc).__name__}: '
                         f'{exc})') from None
    for wrapper in ('model', 'state_dict', 'module'):
        if isinstance(state, dict) and isinstance(state.get(wrapper), dict):
            state = state[wrapper]
    if not isinstance(state, dict) or not all(torch.is_tensor(v) for v in state.values()):
        raise ModelError(f'{path}: expected a mapping of names to tensors')
    return state


def to_timm_layout(state):
    """Return (state in timm names, layout name, entries that have no timm name)."""
    state = {_strip(k): v for k, v in state.items()}
    if not any(k.startswith(('embeddings.', 'encoder.layer.', 'layers.')) for k in state):
        return state, 'timm', ()
    mapped, qkv, unexpected = {}, {}, []
    for key, value in state.items():
        layer = _HF_LAYER_KEY.match(key)
        if key in _HF_TOP:
            mapped[_HF_TOP[key]] = value
        elif layer and layer.group(2) in _HF_QKV:
            qkv.setdefault((int(layer.group(1)), layer.group(3)), [None] * 3)[
                _HF_QKV[layer.group(2)]] = value
        elif layer and layer.group(2) in _HF_LAYER:
            mapped[f'blocks.{layer.group(1)}.{_HF_LAYER[layer.group(2)]}.{layer.group(3)}'] = value
        else:
            unexpected.append(key)
    for (index, kind), parts in sorted(qkv.items()):
        if any(p is None for p in parts):
            raise ModelError(f'layer {index}: query/key/value {kind} incomplete in the file')
        mapped[f'blocks.{index}.attn.qkv.{kind}'] = torch.cat(parts, dim=0)
    return mapped, 'huggingface', tuple(unexpected)


def _strip(key):
    for prefix in ('module.', 'vit.', 'backbone.'):
        if key.startswith(prefix):
            key = key[len(prefix):]
    return key


def load_backbone(model, path):
    """Load pretrained ViT weights into ``model.encoder``; return the LoadReport."""
    state, layout, unexpected = to_timm_layout(read_state_dict(path))
    target = model.encoder.state_dict()
    loaded, adapted, extra = {}, [], list(unexpected)
    for key, value in state.items():
        if key not in target:
            extra.append(key)
            continue
        value, how = _fit(key, value, target[key], model.config, path)
        loaded[key] = value
        if how:
            adapted.append(f'{key} ({how})')
    model.encoder.load_state_dict(loaded, strict=False)
    alphas = tuple(k for k in target if k.endswith('attn.alpha'))  # new: BrightVO's α
    return LoadReport(
        source=str(path), layout=layout, loaded=tuple(loaded), adapted=tuple(adapted),
        missing=tuple(k for k in target if k not in loaded and k not in alphas),
        unexpected=tuple(extra), notes=_config_notes(path, model.config),
        new=tuple(f'encoder.{k}' for k in alphas)
        + tuple(k for k in model.state_dict() if not k.startswith('encoder.')))


def _config_notes(path, config):
    """Compare a Hugging Face config.json beside the weights with the model's settings."""
    side = Path(path).parent / 'config.json'
    try:
        eps = json.loads(side.read_text(encoding='utf-8')).get('layer_norm_eps')
    except (OSError, ValueError, AttributeError):
        return ()
    if eps is None or math.isclose(float(eps), config.norm_eps, rel_tol=1e-9):
        return ()
    return (f'{side} has layer_norm_eps {eps}, the model uses {config.norm_eps}: build it '
            f"with norm_eps={eps} for the backbone's exact features",)


def _fit(key, value, target, config, path):
    """Make a file tensor fit the encoder's; return (tensor, how) or raise ModelError."""
    value = value.to(torch.float32)
    if value.shape == target.shape:
        return value, ''
    if key == 'pos_embed' and value.ndim == 3 and value.shape[2] == target.shape[2]:
        return _resample_positions(value, config.grid, path), (
            f'resampled {value.shape[1] - 1} -> {target.shape[1] - 1} positions')
    if (key == 'patch_embed.proj.weight' and value.shape[1] * 2 == target.shape[1]
            and value.shape[0] == target.shape[0] and value.shape[2:] == target.shape[2:]):
        # both frames through the 3-channel filters, halved: for two equal frames the
        # 6-channel embedding computes exactly what the pretrained one did
        return torch.cat([value, value], dim=1) / 2, 'widened 3 -> 6 input channels'
    raise ModelError(f'{path}: {key} has shape {tuple(value.shape)} in the file but '
                     f'{tuple(target.shape)} in the {config.size} {config.fusion}-fusion model '
                     f'(patch {config.patch}, {config.image_height}x{config.image_width})')


def _resample_positions(pos, grid, path):
    """Bicubic resampling of a square grid of position embeddings to ``grid`` (rows, cols)."""
    n = pos.shape[1] - 1
    side = math.isqrt(n)
    if side * side != n:
        raise ModelError(f'{path}: pos_embed has {n} patch positions, not a square grid')
    return resample_positions(pos, (side, side), grid)


def resample_positions(pos, source_grid, grid):
    """
    Return position embeddings (class token first) of a ``source_grid`` resampled to ``grid``.

    Bicubic, per channel; the class token's is kept. Both grids are (rows, columns).
    """
    cls, patches = pos[:, :1], pos[:, 1:]
    patches = patches.reshape(1, *source_grid, -1).permute(0, 3, 1, 2)
    patches = F.interpolate(patches, size=grid, mode='bicubic', align_corners=False)
    return torch.cat([cls, patches.permute(0, 2, 3, 1).reshape(1, grid[0] * grid[1], -1)], dim=1)
