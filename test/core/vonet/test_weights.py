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
Pretrained backbones: a Hugging Face ViT and its timm/DeiT form give our encoder its features.

The reference is ``transformers``' own ViTModel with random weights, saved the way the hub
ships google/vit-base-patch16-224; the timm layout is built from it by the fused-qkv mapping.
"""

from brightvo_core.errors import ModelError
from brightvo_core.vonet.config import ModelConfig
from brightvo_core.vonet.model import BrightVONet
from brightvo_core.vonet.weights import load_backbone
import pytest
import torch

transformers = pytest.importorskip('transformers')


@pytest.fixture(scope='module')
def hf_vit(tmp_path_factory):
    """Save a ViT-Tiny-sized transformers ViTModel with random weights as on the hub."""
    torch.manual_seed(0)
    config = transformers.ViTConfig(hidden_size=192, num_hidden_layers=12, num_attention_heads=3,
                                    intermediate_size=768, image_size=224, patch_size=16)
    model = transformers.ViTModel(config).eval()  # layer_norm_eps 1e-12 as google's
    with torch.no_grad():  # non-trivial norms and biases, so a swapped name shows
        for name, p in model.named_parameters():
            if 'layernorm' in name or name.endswith('bias'):
                p.add_(0.1 * torch.randn_like(p))
    folder = tmp_path_factory.mktemp('hf_vit')
    model.save_pretrained(folder)
    return model, folder / 'model.safetensors'


def images(batch=2, size=(224, 224), seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.rand((batch, 3, *size), generator=g)


def normalised(model, x):
    return (x - model.pixel_mean) / model.pixel_std


def hf_features(hf, model, x):
    with torch.no_grad():
        return hf(pixel_values=normalised(model, x)).last_hidden_state


def timm_layout(hf_state):
    """Map to what timm / DeiT files hold: fused qkv, timm names, a classifier head."""
    out = {'cls_token': hf_state['embeddings.cls_token'],
           'pos_embed': hf_state['embeddings.position_embeddings'],
           'patch_embed.proj.weight': hf_state['embeddings.patch_embeddings.projection.weight'],
           'patch_embed.proj.bias': hf_state['embeddings.patch_embeddings.projection.bias'],
           'norm.weight': hf_state['layernorm.weight'], 'norm.bias': hf_state['layernorm.bias'],
           'head.weight': torch.zeros(1000, 192), 'head.bias': torch.zeros(1000)}
    for i in range(12):
        h = f'encoder.layer.{i}.'
        for kind in ('weight', 'bias'):
            out[f'blocks.{i}.attn.qkv.{kind}'] = torch.cat(
                [hf_state[f'{h}attention.attention.{n}.{kind}']
                 for n in ('query', 'key', 'value')])
            for ours, theirs in (('attn.proj', 'attention.output.dense'),
                                 ('norm1', 'layernorm_before'), ('norm2', 'layernorm_after'),
                                 ('mlp.fc1', 'intermediate.dense'), ('mlp.fc2', 'output.dense')):
                out[f'blocks.{i}.{ours}.{kind}'] = hf_state[f'{h}{theirs}.{kind}']
    return out


def test_hugging_face_safetensors_give_the_same_features(hf_vit):
    hf, path = hf_vit
    model = BrightVONet(ModelConfig(size='tiny', fusion='joint', norm_eps=1e-12)).eval()
    report = load_backbone(model, path)
    x = images()
    with torch.no_grad():
        ours = model.encoder(normalised(model, x))
    assert (ours - hf_features(hf, model, x)).abs().max() < 1e-5
    assert report.layout == 'huggingface' and not report.missing
    assert set(report.unexpected) == {'pooler.dense.weight', 'pooler.dense.bias'}
    assert 'encoder.blocks.0.attn.alpha' in report.new and 'decoder.pose.weight' in report.new
    assert len(report.loaded) == 4 + 2 + 12 * 12 and not report.notes


def test_another_layer_norm_epsilon_is_noted_and_shows_in_the_features(hf_vit):
    hf, path = hf_vit
    model = BrightVONet(ModelConfig(size='tiny', fusion='joint')).eval()  # timm's 1e-6
    report = load_backbone(model, path)
    assert 'layer_norm_eps 1e-12' in report.summary()
    x = images()
    with torch.no_grad():
        assert (model.encoder(normalised(model, x)) - hf_features(hf, model, x)).abs().max() > 1e-5


def test_image_classification_bin_file_loads_with_its_prefix(hf_vit, tmp_path):
    hf, _ = hf_vit
    state = {f'vit.{k}': v for k, v in hf.state_dict().items() if not k.startswith('pooler')}
    state.update({'classifier.weight': torch.zeros(1000, 192),
                  'classifier.bias': torch.zeros(1000)})
    torch.save(state, tmp_path / 'pytorch_model.bin')
    model = BrightVONet(ModelConfig(size='tiny', fusion='joint', norm_eps=1e-12)).eval()
    report = load_backbone(model, tmp_path / 'pytorch_model.bin')
    assert set(report.unexpected) == {'classifier.weight', 'classifier.bias'}
    x = images(seed=3)
    with torch.no_grad():
        assert (model.encoder(normalised(model, x)) - hf_features(hf, model, x)).abs().max() < 1e-5


def test_timm_layout_built_by_the_fused_qkv_mapping_gives_the_same_features(hf_vit, tmp_path):
    hf, _ = hf_vit
    from safetensors.torch import load_file
    torch.save({'model': timm_layout(load_file(hf_vit[1]))}, tmp_path / 'deit_tiny.pth')
    model = BrightVONet(ModelConfig(size='tiny', fusion='joint', norm_eps=1e-12)).eval()
    report = load_backbone(model, tmp_path / 'deit_tiny.pth')
    assert report.layout == 'timm' and set(report.unexpected) == {'head.weight', 'head.bias'}
    x = images(seed=1)
    with torch.no_grad():
        assert (model.encoder(normalised(model, x)) - hf_features(hf, model, x)).abs().max() < 1e-5


def test_early_fusion_of_two_equal_frames_equals_the_pretrained_vit_at_step_0(hf_vit):
    hf, path = hf_vit
    model = BrightVONet(ModelConfig(size='tiny', fusion='early', norm_eps=1e-12)).eval()
    report = load_backbone(model, path)
    assert any('3 -> 6 input channels' in a for a in report.adapted)
    x = images(seed=2)
    with torch.no_grad():
        ours = model.encode(x, x)  # brightness guidance on, at its initial value
    assert (ours - hf_features(hf, model, x)).abs().max() < 1e-5


def test_position_embeddings_are_resampled_for_another_input_size(hf_vit):
    _, path = hf_vit
    model = BrightVONet(ModelConfig(size='tiny', image_height=128, image_width=384))
    report = load_backbone(model, path)
    assert any('resampled 196 -> 192 positions' in a for a in report.adapted)
    assert model.encoder.pos_embed.shape == (1, 193, 192)
    with torch.no_grad():
        mean, _ = model(images(size=(128, 384)), images(size=(128, 384), seed=1))
    assert torch.isfinite(mean).all()


def test_a_shape_mismatch_is_a_model_error_naming_the_key(hf_vit):
    _, path = hf_vit
    model = BrightVONet(ModelConfig(size='small'))
    with pytest.raises(ModelError, match=r'cls_token has shape \(1, 1, 192\) in the file'):
        load_backbone(model, path)


def test_missing_and_unreadable_files_are_model_errors(tmp_path):
    model = BrightVONet(ModelConfig(size='tiny'))
    with pytest.raises(ModelError, match='nothing is downloaded'):
        load_backbone(model, tmp_path / 'vit.safetensors')
    (tmp_path / 'broken.bin').write_bytes(b'not a checkpoint')
    with pytest.raises(ModelError, match='broken.bin: not a readable weights file'):
        load_backbone(model, tmp_path / 'broken.bin')
    torch.save({'epoch': 3}, tmp_path / 'odd.pt')
    with pytest.raises(ModelError, match='mapping of names to tensors'):
        load_backbone(model, tmp_path / 'odd.pt')


def test_a_partial_file_reports_what_is_missing(hf_vit, tmp_path):
    hf, _ = hf_vit
    state = {k: v for k, v in hf.state_dict().items() if not k.startswith('layernorm.')}
    torch.save(state, tmp_path / 'partial.bin')
    report = load_backbone(BrightVONet(ModelConfig(size='tiny')), tmp_path / 'partial.bin')
    assert set(report.missing) == {'norm.weight', 'norm.bias'}
    assert 'missing (2): norm.weight, norm.bias' in report.summary()
