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
Inference: camera images -> relative pose with variances, in the configured precision mode.

Modes (all measured by ``brightvo bench``, each checked against fp32 by the tests):
``fp32`` eager; ``bf16`` autocast (AMX-BF16; patch embedding and brightness convolutions stay
fp32 because of a oneDNN bf16 convolution defect); ``compile`` and ``compile-bf16``
(torch.compile, inductor); ``int8`` dynamic quantisation of the linear layers (oneDNN).
"""

import copy
import time
import warnings

from brightvo_core.config import INFERENCE_MODES as MODES
from brightvo_core.errors import ModelError
import cv2
import numpy as np
import torch


def image_to_tensor(image, height, width):
    """One uint8/uint16 image (H, W) or (H, W, 3) -> tensor (1, 3, height, width) in [0, 1]."""
    scale = 65535.0 if image.dtype == np.uint16 else 255.0
    image = cv2.resize(image, (width, height), interpolation=cv2.INTER_AREA)
    tensor = torch.from_numpy(np.ascontiguousarray(image)).to(torch.float32).div_(scale)
    if tensor.ndim == 2:
        tensor = tensor.unsqueeze(0).expand(3, -1, -1)
    else:
        tensor = tensor.permute(2, 0, 1)
    return tensor.unsqueeze(0).contiguous()


class Predictor:
    """
    A BrightVONet prepared for one inference mode; ``predict`` on a pair of images.

    ``threads`` sets torch's intra-op thread count for the whole process (torch has one pool).
    Construction runs ``warmup`` passes, so the first real frame is not the slow one.
    """

    def __init__(self, model, mode='fp32', threads=2, warmup=3):
        if mode not in MODES:
            raise ModelError(f'inference mode {mode!r}: expected one of {", ".join(MODES)}')
        torch.set_num_threads(int(threads))
        self.mode = mode
        self.config = model.config
        self._model = model.eval()
        self._net = _prepare(self._model, mode)
        self._cache = None
        shape = (1, 3, self.config.image_height, self.config.image_width)
        sample = torch.rand(shape, generator=torch.Generator().manual_seed(0))
        for _ in range(warmup):
            self._infer(sample, sample)

    def preprocess(self, image):
        return image_to_tensor(image, self.config.image_height, self.config.image_width)

    def predict(self, previous, current, key_previous=None, key_current=None):
        """
        Return (pose [t (m), rotvec (rad)], variances) of T_cprev_ccur, both numpy (6,).

        With keys (e.g. stamps), the current frame's preprocessing is reused as the next
        call's previous frame.
        """
        cached = self._cache
        if key_previous is not None and cached is not None and cached[0] == key_previous:
            prev = cached[1]
        else:
            prev = self.preprocess(previous)
        cur = self.preprocess(current)
        self._cache = (key_current, cur) if key_current is not None else None
        pose, variance = self._infer(prev, cur)
        return pose[0].numpy().astype(np.float64), variance[0].numpy().astype(np.float64)

    def _infer(self, prev, cur):
        with torch.inference_mode(), torch.autocast('cpu', dtype=torch.bfloat16,
                                                    enabled=self.mode.endswith('bf16')):
            mean, log_var = self._net(prev, cur)
        return self._model.denormalise(mean, log_var)

    def timed(self, previous, current):
        """Return (preprocess seconds, inference seconds) of one uncached pair."""
        start = time.perf_counter()
        prev, cur = self.preprocess(previous), self.preprocess(current)
        middle = time.perf_counter()
        self._infer(prev, cur)
        return middle - start, time.perf_counter() - middle


def _prepare(model, mode):
    if mode == 'int8':
        # oneDNN is the engine that uses AMX-INT8 here (the default x86 engine does not)
        torch.backends.quantized.engine = 'onednn'
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')  # torch.ao's deprecation notice, once per layer
            return torch.ao.quantization.quantize_dynamic(copy.deepcopy(model),
                                                          {torch.nn.Linear}, dtype=torch.qint8)
    if mode.startswith('compile'):
        # freezing folds the weights into the graph as constants, which lets inductor prepack
        # them for oneDNN (ViT-S compile+bf16: 52 ms with it, 72 ms without, 2 cores)
        import torch._inductor.config as inductor_config
        inductor_config.freezing = True
        return torch.compile(model, dynamic=False)
    return model
