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

"""The network front end sees undistorted images: the demo network, a real lens."""

import itertools

from brightvo_core.camera import Camera
from brightvo_core.config import NetworkConfig
from brightvo_core.frontends import build_frontend
from brightvo_core.frontends.network import load_network_frontend
from brightvo_core.types import CameraIntrinsics, ImageFrame
import cv2
import numpy as np

LENS = CameraIntrinsics(752, 480, 458.654, 457.296, 367.215, 248.375, 'plumb_bob',
                        (-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05, 0.0), 'cam0')


def frames():
    rng = np.random.default_rng(4)
    texture = cv2.GaussianBlur(rng.integers(0, 255, (480, 760), dtype=np.uint8), (0, 0), 2)
    return [ImageFrame(i * 50_000_000, np.ascontiguousarray(texture[:, 4 * i:4 * i + 752]))
            for i in range(3)]


def test_the_network_gets_each_frame_undistorted_once():
    network = load_network_frontend(NetworkConfig())
    on_lens = build_frontend('brightvo', LENS, network=network)
    camera = Camera(LENS)
    remapped = [ImageFrame(f.t_ns, camera.remap(f.image)) for f in frames()]
    calls = []
    original = camera.remap
    on_lens.camera.remap = lambda image: calls.append(1) or original(image)
    got = [on_lens.estimate(a, b) for a, b in itertools.pairwise(frames())]
    # separate predictors: each keeps the previous frame's input by its stamp
    plain = load_network_frontend(NetworkConfig())
    want = [plain.estimate(a, b) for a, b in itertools.pairwise(remapped)]
    for g, w in zip(got, want, strict=True):
        np.testing.assert_allclose(g.T_cprev_ccur, w.T_cprev_ccur, atol=1e-6)
    assert len(calls) == 3  # three frames, each remapped once (current, then previous)
    # and the lens makes a difference to what the network says
    raw = load_network_frontend(NetworkConfig()).estimate(*frames()[:2])
    assert not np.allclose(raw.T_cprev_ccur, want[0].T_cprev_ccur, atol=1e-6)
