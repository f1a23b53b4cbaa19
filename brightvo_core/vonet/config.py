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
The network's architecture as one frozen value: what a checkpoint stores and rebuilds.

Everything that changes tensor shapes lives here, so a checkpoint written by one build can be
checked against the model another build would construct before any weight is touched.
"""

import dataclasses
from dataclasses import dataclass
import json

from brightvo_core.errors import ModelError

# name -> (embedding dim, layers, heads): the ViT / DeiT family sizes
SIZES = {'base': (768, 12, 12), 'small': (384, 12, 6), 'tiny': (192, 12, 3)}
FUSIONS = ('early', 'joint')
# ImageNet statistics: what every public ViT checkpoint was trained with
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


@dataclass(frozen=True)
class ModelConfig:
    """
    Architecture of a BrightVO network.

    ``fusion`` is how the two frames enter the encoder: ``joint`` attends over both frames'
    tokens (the paper's form, with a temporal embedding), ``early`` stacks the two frames
    into a 6-channel patch embedding (half the tokens: about 2x faster on a CPU; the
    measured default, see ``brightvo bench``).
    """

    size: str = 'tiny'
    fusion: str = 'early'
    image_height: int = 224
    image_width: int = 224
    patch: int = 16
    brightness_channels: int = 32
    # the illumination estimator runs on the image downsampled by this factor and its map is
    # upsampled again: illumination is smooth, and at full resolution the 9x9 depth-wise conv
    # cost a third of a ViT-S forward on 2 CPU cores (34 ms of 111 ms at 224x224)
    brightness_stride: int = 4
    mlp_ratio: float = 4.0
    drop_path: float = 0.1
    # LayerNorm epsilon: 1e-6 in timm / DeiT weights, 1e-12 in Hugging Face ViT configs;
    # use the backbone's own value or its features drift by ~1e-4
    norm_eps: float = 1e-6
    pixel_mean: tuple = IMAGENET_MEAN
    pixel_std: tuple = IMAGENET_STD

    def __post_init__(self):
        if self.size not in SIZES:
            raise ModelError(f'model size {self.size!r}: expected one of {", ".join(SIZES)}')
        if self.fusion not in FUSIONS:
            raise ModelError(f'fusion {self.fusion!r}: expected one of {", ".join(FUSIONS)}')
        for name in ('image_height', 'image_width'):
            value = getattr(self, name)
            if value <= 0 or value % self.patch:
                raise ModelError(f'{name} {value}: must be a positive multiple of the '
                                 f'patch size {self.patch}')
        if self.brightness_channels < 1:
            raise ModelError(f'brightness_channels {self.brightness_channels}: must be >= 1')
        if self.brightness_stride < 1 or self.patch % self.brightness_stride:
            raise ModelError(f'brightness_stride {self.brightness_stride}: must divide the '
                             f'patch size {self.patch}')
        if not 0.0 <= self.drop_path < 1.0:
            raise ModelError(f'drop_path {self.drop_path}: must be in [0, 1)')
        object.__setattr__(self, 'pixel_mean', tuple(float(v) for v in self.pixel_mean))
        object.__setattr__(self, 'pixel_std', tuple(float(v) for v in self.pixel_std))

    @property
    def dim(self):
        return SIZES[self.size][0]

    @property
    def depth(self):
        return SIZES[self.size][1]

    @property
    def heads(self):
        return SIZES[self.size][2]

    @property
    def grid(self):
        """Return the patch grid of one frame as (rows, columns)."""
        return self.image_height // self.patch, self.image_width // self.patch

    def to_json(self):
        return json.dumps(dataclasses.asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text):
        try:
            values = json.loads(text)
        except (TypeError, ValueError) as exc:
            raise ModelError(f'model config is not valid JSON: {exc}') from None
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ModelError(f'model config has unknown fields {unknown} (a newer brightvo?)')
        return cls(**values)
