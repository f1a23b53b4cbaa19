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

"""Checkpoints: a round trip gives the same network; wrong files fail with a clear ModelError."""

import json

from brightvo_core.errors import ModelError
from brightvo_core.vonet.checkpoint import load_checkpoint, save_checkpoint
from brightvo_core.vonet.config import ModelConfig
from brightvo_core.vonet.model import BrightVONet
import pytest
from safetensors.torch import load_file, save_file
import torch


def trained_looking(fusion='joint'):
    torch.manual_seed(0)
    model = BrightVONet(ModelConfig(size='tiny', fusion=fusion, image_height=32, image_width=64))
    with torch.no_grad():
        for p in model.parameters():
            p.add_(0.01 * torch.randn_like(p))
    model.set_target_statistics([0, 0, 0.8, 0, 0.002, 0], [0.05, 0.02, 0.4, 1e-3, 8e-3, 1e-3])
    return model.eval()


def outputs(model, seed=0):
    g = torch.Generator().manual_seed(seed)
    x = torch.rand((2, 3, 32, 64), generator=g)
    with torch.no_grad():
        return model.denormalise(*model(x, x.flip(-1)))


def test_round_trip_gives_the_same_outputs_config_and_info(tmp_path):
    model = trained_looking()
    save_checkpoint(tmp_path / 'm.safetensors', model, {'trained_on': 'sim day'})
    loaded, config, info = load_checkpoint(tmp_path / 'm.safetensors')
    assert config == model.config and info == {'trained_on': 'sim day'}
    for a, b in zip(outputs(model), outputs(loaded), strict=True):
        assert torch.equal(a, b)
    assert torch.equal(loaded.target_std, model.target_std)


def test_half_precision_storage_halves_the_file_and_stays_close(tmp_path):
    model = trained_looking('early')
    save_checkpoint(tmp_path / 'full.safetensors', model)
    save_checkpoint(tmp_path / 'half.safetensors', model, dtype=torch.float16)
    full, half = (tmp_path / 'full.safetensors').stat().st_size, (
        tmp_path / 'half.safetensors').stat().st_size
    assert half < 0.55 * full
    loaded, _, _ = load_checkpoint(tmp_path / 'half.safetensors')
    assert loaded.target_std.dtype == torch.float32
    pose, _ = outputs(model)
    pose16, _ = outputs(loaded)
    assert torch.allclose(pose, pose16, rtol=2e-2, atol=1e-4)


def rewrite(path, out, metadata=None, tensors=None):
    from safetensors import safe_open
    with safe_open(str(path), framework='pt') as handle:
        meta = dict(handle.metadata())
    meta.update(metadata or {})
    state = load_file(str(path))
    state.update(tensors or {})
    save_file(state, str(out), metadata=meta)
    return out


@pytest.mark.parametrize('metadata, words', [
    ({'format_version': '2'}, 'format version 2, this brightvo reads version 1'),
    ({'architecture': 'tsformer'}, "architecture 'tsformer'"),
    ({'format': 'other'}, 'not a brightvo checkpoint'),
    ({'config': json.dumps({'size': 'tiny', 'heads': 4})}, 'unknown fields'),
])
def test_other_versions_and_architectures_are_refused(tmp_path, metadata, words):
    save_checkpoint(tmp_path / 'm.safetensors', trained_looking())
    bad = rewrite(tmp_path / 'm.safetensors', tmp_path / 'bad.safetensors', metadata)
    with pytest.raises(ModelError, match=words):
        load_checkpoint(bad)


def test_tensors_that_do_not_fit_the_stored_config_are_refused(tmp_path):
    save_checkpoint(tmp_path / 'm.safetensors', trained_looking())
    bad = rewrite(tmp_path / 'm.safetensors', tmp_path / 'bad.safetensors',
                  tensors={'encoder.cls_token': torch.zeros(1, 1, 384)})
    with pytest.raises(ModelError, match=r'encoder.cls_token has shape \(1, 1, 384\)'):
        load_checkpoint(bad)


def test_missing_or_foreign_files_are_refused(tmp_path):
    with pytest.raises(ModelError, match='no such checkpoint'):
        load_checkpoint(tmp_path / 'none.safetensors')
    (tmp_path / 'x.safetensors').write_bytes(b'\x00' * 64)
    with pytest.raises(ModelError, match='not a safetensors checkpoint'):
        load_checkpoint(tmp_path / 'x.safetensors')
    save_file({'w': torch.zeros(2)}, str(tmp_path / 'plain.safetensors'))
    with pytest.raises(ModelError, match='not a brightvo checkpoint'):
        load_checkpoint(tmp_path / 'plain.safetensors')
