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

"""The BrightVO network as a front end: a Predictor behind the RelativePoseEstimator interface."""

from brightvo_core.geometry import make_transform, so3_exp
from brightvo_core.types import RelativePose
import numpy as np

# trained by the recipe in brightvo_core/vonet/demo/README.md
DEMO_CHECKPOINT = 'brightvo_tiny_sim.safetensors'


class NetworkFrontend:
    """
    Metric relative poses from the network, each with its predicted (diagonal) covariance.

    ``camera`` (brightvo_core.camera.Camera): the network sees undistorted, rectified images,
    as it was trained on; None: the images as they come.
    """

    name = 'brightvo'
    metric = True
    learned = True  # its poses' scale errs slowly (RelativePose.learned)

    def __init__(self, predictor, camera=None):
        self.predictor = predictor
        self.camera = camera
        self.counters = {}
        self._remapped = (None, None)  # (t_ns, image) of the last current frame

    def with_camera(self, camera):
        """Return this network (the same predictor) on another camera's images."""
        return NetworkFrontend(self.predictor, camera)

    def estimate(self, previous, current):
        pose, variance = self.predictor.predict(self._image(previous), self._image(current),
                                                previous.t_ns, current.t_ns)
        T = make_transform(so3_exp(pose[3:]), pose[:3])
        # the network predicts [t, r]; the smoother wants [rotation, translation]
        covariance = np.diag(np.concatenate([variance[3:], variance[:3]]))
        relative = RelativePose(previous.t_ns, current.t_ns, T, covariance, metric=True,
                                learned=True)
        return relative if self.camera is None else self.camera.to_raw(relative)

    def _image(self, frame):
        if self.camera is None or self.camera.identity:
            return frame.image
        if self._remapped[0] != frame.t_ns:  # each frame is remapped once (current, then previous)
            self._remapped = (frame.t_ns, self.camera.remap(frame.image))
        return self._remapped[1]


def demo_checkpoint():
    """Return the checkpoint shipped in the package (trained on simulator sequences only)."""
    from importlib.resources import files
    return files('brightvo_core.vonet') / 'demo' / DEMO_CHECKPOINT


def load_network_frontend(network_config, checkpoint=None):
    """Build a NetworkFrontend from config (``checkpoint`` overrides it; none: the demo one)."""
    from brightvo_core.errors import ModelError
    from brightvo_core.vonet.checkpoint import load_checkpoint
    from brightvo_core.vonet.predictor import Predictor

    path = checkpoint or network_config.checkpoint or demo_checkpoint()
    if not (checkpoint or network_config.checkpoint) and not path.is_file():
        raise ModelError(f'{path}: the demo checkpoint is not in this installation; give a '
                         'checkpoint (--checkpoint, network.checkpoint)')
    model, _, _ = load_checkpoint(path)
    return NetworkFrontend(Predictor(model, network_config.mode, network_config.threads))
