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

"""One root error and one subclass per domain; boundaries translate foreign errors into these."""


class BrightVOError(Exception):
    """Root of every error brightvo raises on purpose; the CLI prints it as one line."""


class ConfigError(BrightVOError):
    """A configuration value is missing, of the wrong type or out of range."""


class DatasetError(BrightVOError):
    """Input data (a file, a bag, a message) cannot be read or is invalid."""


class EvaluationError(BrightVOError):
    """Trajectories cannot be compared (too few poses, no association, degenerate alignment)."""


class GeometryError(BrightVOError):
    """A transform, rotation or covariance has the wrong shape or is not valid."""


class ModelError(BrightVOError):
    """Network weights or checkpoints cannot be loaded or do not fit the architecture."""


class EstimatorError(BrightVOError):
    """The back end cannot produce an estimate (failed update, divergence)."""
