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
The BrightVO network: model, weights I/O, checkpoints, inference and training.

``config`` (architecture as a value) -> ``model`` (brightness estimator, brightness-guided ViT,
pose decoder) -> ``weights`` (pretrained timm / Hugging Face backbones) and ``checkpoint``
(our safetensors files) -> ``predictor`` (images in, pose + variances out, per precision
mode) -> ``frontends.network`` (the pipeline's interface). ``data`` and ``training`` make
checkpoints; ``bench`` times the predictor. Importing this package imports no torch.
"""
