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
Inference modes: every mode agrees with fp32 on the same input and repeats itself bit for bit.

A mode that is fast and wrong must not ship (on AMX CPUs a bf16 6-channel convolution is
wrong: the patch embedding must stay fp32 under autocast).
"""

from brightvo_core.errors import ModelError
from brightvo_core.frontends.network import NetworkFrontend
from brightvo_core.types import ImageFrame
from brightvo_core.vonet.bench import cosine, synthetic_pairs
from brightvo_core.vonet.config import ModelConfig
from brightvo_core.vonet.model import BrightVONet
from brightvo_core.vonet.predictor import image_to_tensor, Predictor
import numpy as np
import pytest
import torch

COSINE_FLOOR = {'bf16': 0.999, 'int8': 0.99, 'compile': 0.99999, 'compile-bf16': 0.999}


@pytest.fixture(scope='module')
def model():
    torch.manual_seed(0)
    net = BrightVONet(ModelConfig(size='tiny', fusion='early', image_height=64,
                                  image_width=192))
    with torch.no_grad():  # away from the identity init, so the brightness path is exercised
        for p in [*net.brightness.parameters(), net.brightness_gate.weight]:
            p.add_(0.05 * torch.randn_like(p))
    return net.eval()


@pytest.fixture(scope='module')
def pairs():
    return synthetic_pairs(4, height=120, width=397)


def outputs(predictor, pairs):
    return np.concatenate([np.concatenate([p, np.log(v)])
                           for p, v in (predictor.predict(a, b) for a, b in pairs)])


@pytest.fixture(scope='module')
def reference(model, pairs):
    return outputs(Predictor(model, 'fp32', warmup=1), pairs)


@pytest.mark.parametrize('mode', ['bf16', 'int8', 'compile', 'compile-bf16'])
def test_every_mode_agrees_with_fp32_and_repeats_bit_for_bit(model, pairs, reference, mode):
    predictor = Predictor(model, mode, warmup=1)
    first = outputs(predictor, pairs)
    assert cosine(first, reference) >= COSINE_FLOOR[mode], mode
    assert np.array_equal(outputs(predictor, pairs), first)


def test_patch_embedding_stays_float32_under_autocast(model):
    x = torch.rand(1, 6, 64, 192, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        full = model.encoder.patch_embed(x)
        with torch.autocast('cpu', dtype=torch.bfloat16):
            auto = model.encoder.patch_embed(x)
    assert auto.dtype == torch.float32 and torch.equal(auto, full)


def test_unknown_mode_is_refused(model):
    with pytest.raises(ModelError, match='inference mode'):
        Predictor(model, 'fp8')


def test_preprocessing_handles_mono8_mono16_and_rgb8():
    mono = np.full((40, 100), 255, np.uint8)
    deep = np.full((40, 100), 65535, np.uint16)
    rgb = np.zeros((40, 100, 3), np.uint8)
    rgb[..., 0] = 255
    for image in (mono, deep):
        t = image_to_tensor(image, 32, 64)
        assert t.shape == (1, 3, 32, 64) and torch.allclose(t, torch.ones_like(t))
    t = image_to_tensor(rgb, 32, 64)
    assert t[0, 0].min() == 1.0 and t[0, 1:].max() == 0.0


def test_cached_previous_frame_gives_the_same_answer(model, pairs):
    predictor = Predictor(model, 'fp32', warmup=0)
    (a, b), (_, c) = pairs[0], pairs[1]
    c = pairs[1][0]
    predictor.predict(a, b, key_previous=1, key_current=2)
    cached = predictor.predict(b, c, key_previous=2, key_current=3)
    fresh = Predictor(model, 'fp32', warmup=0).predict(b, c)
    assert np.array_equal(cached[0], fresh[0])


def test_network_front_end_gives_metric_pose_with_rotation_first_covariance(model, pairs):
    model.set_target_statistics([0, 0, 1.0, 0, 0, 0], [0.1, 0.1, 0.5, 1e-3, 2e-3, 1e-3])
    try:
        frontend = NetworkFrontend(Predictor(model, 'fp32', warmup=0))
        a, b = pairs[0]
        rel = frontend.estimate(ImageFrame(0, a), ImageFrame(100_000_000, b))
        pose, variance = frontend.predictor.predict(a, b)
    finally:
        model.set_target_statistics(np.zeros(6), np.ones(6))
    assert rel.metric and rel.t_cur_ns == 100_000_000
    assert np.allclose(rel.T_cprev_ccur[:3, 3], pose[:3])
    assert np.allclose(np.diag(rel.covariance_rot_trans), np.concatenate([variance[3:],
                                                                          variance[:3]]))
    angle = np.degrees(np.linalg.norm(pose[3:]))
    assert np.isclose(np.degrees(np.arccos((np.trace(rel.T_cprev_ccur[:3, :3]) - 1) / 2)),
                      angle, atol=1e-4)
