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

"""Recent per-stage durations, bounded so that memory stays flat over a long run."""

import collections
import threading
import time

import numpy as np

_TIMING_HISTORY = 10_000


class StageTimings:
    """
    Recent per-stage durations in ms (bounded, so memory stays flat).

    Thread-safe: the node's diagnostics read them while the estimator records.
    """

    def __init__(self):
        self._ms = collections.defaultdict(lambda: collections.deque(maxlen=_TIMING_HISTORY))
        self._lock = threading.Lock()

    def record(self, stage, start_s):
        with self._lock:
            self._ms[stage].append((time.perf_counter() - start_s) * 1e3)

    def summary(self):
        with self._lock:
            stages = {stage: list(v) for stage, v in self._ms.items() if v}
        return {stage: {'median_ms': float(np.median(v)), 'p90_ms': float(np.percentile(v, 90)),
                        'p99_ms': float(np.percentile(v, 99)), 'n': len(v)}
                for stage, v in stages.items()}

    def values(self, stage):
        with self._lock:
            return list(self._ms[stage])
