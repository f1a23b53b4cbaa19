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
BrightVO checkpoints: safetensors with the architecture and a format version inside.

A checkpoint is self-describing: its metadata holds the ModelConfig (JSON), the format
version and free-form training facts; the target normalisation statistics are buffers of
the model, so they are in the tensors. Nothing is unpickled on load.
"""

import json
from pathlib import Path

from brightvo_core.errors import ModelError
from brightvo_core.fileio import atomic_output
from brightvo_core.vonet.config import ModelConfig
from brightvo_core.vonet.model import BrightVONet
import torch

FORMAT = 'brightvo-checkpoint'
FORMAT_VERSION = 1
ARCHITECTURE = 'brightvo-vit'


def save_checkpoint(path, model, info=None, dtype=torch.float32):
    """
    Write ``model`` atomically; ``info`` (JSON-able) records how it was made.

    ``dtype=torch.float16`` halves the file (the shipped demo checkpoint); weights are read
    back as float32.
    """
    from safetensors.torch import save_file
    tensors = {k: v.detach().to('cpu', dtype if v.is_floating_point() else v.dtype).contiguous()
               for k, v in model.state_dict().items()}
    metadata = {'format': FORMAT, 'format_version': str(FORMAT_VERSION),
                'architecture': ARCHITECTURE, 'config': model.config.to_json(),
                'info': json.dumps(info or {}, sort_keys=True)}
    with atomic_output(path) as tmp:
        save_file(tensors, str(tmp), metadata=metadata)
        tmp.chmod(0o644)  # safetensors creates it private; a checkpoint is meant to be shared


def read_metadata(path):
    """Return the checkpoint's metadata after checking format, version and architecture."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f'{path}: no such checkpoint')
    from safetensors import safe_open
    try:
        with safe_open(str(path), framework='pt') as handle:
            metadata = handle.metadata() or {}
    except Exception as exc:  # noqa: BLE001 (safetensors raises its own error types)
        raise ModelError(f'{path}: not a safetensors checkpoint ({exc})') from None
    if metadata.get('format') != FORMAT:
        raise ModelError(f'{path}: not a brightvo checkpoint (format '
                         f'{metadata.get("format")!r}); backbone weights load with '
                         '--pretrained, not as a checkpoint')
    if metadata.get('format_version') != str(FORMAT_VERSION):
        raise ModelError(f'{path}: checkpoint format version {metadata.get("format_version")}, '
                         f'this brightvo reads version {FORMAT_VERSION}')
    if metadata.get('architecture') != ARCHITECTURE:
        raise ModelError(f'{path}: architecture {metadata.get("architecture")!r}, expected '
                         f'{ARCHITECTURE!r}')
    return metadata


def load_checkpoint(path):
    """Return (model in eval mode, ModelConfig, info dict) from a checkpoint file."""
    metadata = read_metadata(path)
    config = ModelConfig.from_json(metadata['config'])
    model = BrightVONet(config)
    from safetensors.torch import load_file
    state = load_file(str(path))
    expected = model.state_dict()
    missing = sorted(set(expected) - set(state))
    unexpected = sorted(set(state) - set(expected))
    if missing or unexpected:
        raise ModelError(f'{path}: tensors do not fit the {config.size} {config.fusion} model '
                         f'(missing {missing[:5]}, unexpected {unexpected[:5]})')
    for key, value in state.items():
        if value.shape != expected[key].shape:
            raise ModelError(f'{path}: {key} has shape {tuple(value.shape)}, the model '
                             f'expects {tuple(expected[key].shape)}')
    model.load_state_dict({k: v.to(expected[k].dtype) for k, v in state.items()})
    return model.eval(), config, json.loads(metadata.get('info', '{}'))
