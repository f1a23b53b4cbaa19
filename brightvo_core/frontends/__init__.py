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
Front ends: pairs of images -> relative camera motion with a covariance.

Everything the pipeline needs from a front end is ``RelativePoseEstimator``. The network
(vonet), the classical baseline and test doubles implement it.
"""

from typing import Protocol


class RelativePoseEstimator(Protocol):
    """Estimate T_cprev_ccur between two frames, or None when the pair gives no estimate."""

    name: str

    def estimate(self, previous, current):
        """Return a RelativePose (covariance in [rot, trans] order) or None."""
