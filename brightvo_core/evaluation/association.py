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

"""Match two trajectories pose by pose: by timestamp within a tolerance, or by index."""

from brightvo_core.errors import EvaluationError
import numpy as np


def associate(est, ref, max_difference_ns):
    """
    Return (est_matched, ref_matched): the same number of poses, pairwise corresponding.

    With stamps on both, each estimate pose takes the nearest reference stamp within
    ``max_difference_ns``, one to one (a reference pose claimed twice goes to the closer
    estimate). Without stamps on either, poses pair by index and the counts must agree.
    """
    if est.stamps_ns is None and ref.stamps_ns is None:
        if len(est) != len(ref):
            raise EvaluationError(f'trajectories without timestamps pair by index but have '
                                  f'{len(est)} and {len(ref)} poses')
        return est, ref
    if est.stamps_ns is None or ref.stamps_ns is None:
        raise EvaluationError('one trajectory has timestamps and the other has none: give '
                              'both times (e.g. a KITTI times file) or neither')
    est_idx, ref_idx = _nearest_pairs(est.stamps_ns, ref.stamps_ns, int(max_difference_ns))
    if len(est_idx) == 0:
        raise EvaluationError(f'no poses match within {max_difference_ns / 1e9:.6f} s '
                              f'(estimate {_span(est.stamps_ns)}, reference '
                              f'{_span(ref.stamps_ns)})')
    return est.subset(est_idx), ref.subset(ref_idx)


def _span(stamps):
    return f'{stamps[0] / 1e9:.3f}..{stamps[-1] / 1e9:.3f} s'


def _nearest_pairs(a, b, tol):
    right = np.clip(np.searchsorted(b, a), 1, len(b) - 1) if len(b) > 1 else np.zeros_like(a)
    left = np.maximum(right - 1, 0)
    pick_left = np.abs(a - b[left]) <= np.abs(b[right] - a)
    nearest = np.where(pick_left, left, right)
    diff = np.abs(b[nearest] - a)
    ok = diff <= tol
    candidates = sorted(zip(diff[ok], np.flatnonzero(ok), nearest[ok], strict=True))
    used_a, used_b, pairs = set(), set(), []
    for _, i, j in candidates:
        if i not in used_a and j not in used_b:
            used_a.add(i)
            used_b.add(j)
            pairs.append((i, j))
    pairs.sort()
    est_idx = np.array([p[0] for p in pairs], dtype=int)
    ref_idx = np.array([p[1] for p in pairs], dtype=int)
    return est_idx, ref_idx
