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

"""The network's structure: shapes, identity at initialisation, chained layers, time order."""

from brightvo_core.errors import ModelError
from brightvo_core.vonet.config import ModelConfig
from brightvo_core.vonet.model import BrightVONet
import pytest
import torch


def small(fusion='early', **kwargs):
    return ModelConfig(size='tiny', fusion=fusion, image_height=32, image_width=64, **kwargs)


def pair(seed=0, batch=2, config=None):
    config = config or small()
    g = torch.Generator().manual_seed(seed)
    shape = (batch, 3, config.image_height, config.image_width)
    return torch.rand(shape, generator=g), torch.rand(shape, generator=g)


def perturbed(model, seed=1):
    """Move the BrightVO parts away from their identity initialisation."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in [*model.brightness.parameters(), model.brightness_gate.weight]:
            p.add_(0.1 * torch.randn(p.shape, generator=g))
    return model


@pytest.mark.parametrize('fusion', ['early', 'joint'])
def test_outputs_have_six_values_and_six_log_variances(fusion):
    model = BrightVONet(small(fusion)).eval()
    mean, log_var = model(*pair())
    assert mean.shape == (2, 6) and log_var.shape == (2, 6)
    tokens = model.encode(*pair())
    assert tokens.shape == (2, 1 + 2 * 4 * (1 if fusion == 'early' else 2), 192)


@pytest.mark.parametrize('fusion', ['early', 'joint'])
def test_at_initialisation_brightness_guidance_equals_the_plain_vit(fusion):
    model = BrightVONet(small(fusion)).eval()
    prev, cur = pair()
    with torch.no_grad():
        guided = model.encode(prev, cur)
        plain = model.encode(prev, cur, brightness=False)
        _, enhanced = model.brightness(prev)
    assert torch.equal(enhanced, prev)
    assert torch.allclose(guided, plain, atol=1e-6)
    # and once trained away from the identity, the guidance changes the features
    with torch.no_grad():
        moved = perturbed(model).encode(prev, cur)
    assert (moved - plain).abs().max() > 1e-3


def test_each_layer_consumes_the_previous_layers_output():
    model = BrightVONet(small()).eval()
    prev, cur = pair()
    with torch.no_grad():
        x = model.encoder.embed(torch.cat([(prev - model.pixel_mean) / model.pixel_std,
                                           (cur - model.pixel_mean) / model.pixel_std], 1))
        x = torch.cat([(model.encoder.cls_token + model.encoder.pos_embed[:, :1]).expand(
            2, -1, -1), x], 1)
        for block in model.encoder.blocks:
            x = block(x)
        chained = model.encoder.norm(x)
        assert torch.allclose(model.encode(prev, cur, brightness=False), chained, atol=1e-6)
        # a change in the first block reaches the output only through the chain
        model.encoder.blocks[0].mlp.fc2.bias.add_(torch.linspace(-1.0, 1.0, 192))
        assert (model.encode(prev, cur, brightness=False) - chained).abs().max() > 1e-2


def test_joint_fusion_knows_which_frame_came_first():
    model = BrightVONet(small('joint')).eval()
    prev, cur = pair()
    with torch.no_grad():
        forward, _ = model(prev, cur)
        backward, _ = model(cur, prev)
    assert (forward - backward).abs().max() > 1e-4


def test_new_parts_receive_gradients_from_the_first_step():
    model = BrightVONet(small())
    mean, log_var = model(*pair())
    (mean.square().sum() + log_var.sum()).backward()
    for name in ('brightness.conv_out.weight', 'brightness_gate.weight',
                 'encoder.blocks.0.attn.alpha'):
        grad = dict(model.named_parameters())[name].grad
        assert grad is not None and grad.abs().max() > 0, name


def test_denormalise_applies_the_stored_statistics():
    model = BrightVONet(small())
    model.set_target_statistics([0, 0, 1.0, 0, 0.01, 0], [0.1, 0.1, 0.5, 1e-3, 1e-2, 1e-3])
    pose, variance = model.denormalise(torch.ones(1, 6), torch.zeros(1, 6))
    assert torch.allclose(pose, torch.tensor([[0.1, 0.1, 1.5, 1e-3, 0.02, 1e-3]]))
    assert torch.allclose(variance, torch.tensor([[0.01, 0.01, 0.25, 1e-6, 1e-4, 1e-6]]))
    model.calibrate_variances([4.0, 1, 1, 1, 1, 9.0])
    _, calibrated = model.denormalise(torch.ones(1, 6), torch.zeros(1, 6))
    assert torch.allclose(calibrated, torch.tensor([[0.04, 0.01, 0.25, 1e-6, 1e-4, 9e-6]]))


@pytest.mark.parametrize('kwargs, words', [
    ({'size': 'huge'}, 'model size'), ({'fusion': 'late'}, 'fusion'),
    ({'image_height': 100}, 'image_height 100'), ({'drop_path': 1.5}, 'drop_path')])
def test_bad_architecture_values_are_named(kwargs, words):
    with pytest.raises(ModelError, match=words):
        ModelConfig(**kwargs)


def test_config_round_trips_through_json_and_rejects_unknown_fields():
    config = small('joint')
    assert ModelConfig.from_json(config.to_json()) == config
    with pytest.raises(ModelError, match='unknown fields'):
        ModelConfig.from_json('{"size": "tiny", "layers": 3}')
