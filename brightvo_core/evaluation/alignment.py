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

"""Umeyama least-squares alignment of an estimate onto a reference (SE(3) or Sim(3))."""

from brightvo_core.errors import EvaluationError
from brightvo_core.geometry import make_transform
import numpy as np


def umeyama(src, dst, with_scale):
    """
    Return (R, t, s) minimising sum ||dst_i - (s R src_i + t)||^2 (Umeyama 1991).

    src, dst: (N, 3) corresponding points. Without scale, s = 1.
    """
    src = np.asarray(src, dtype=float)
    dst = np.asarray(dst, dtype=float)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 3:
        raise EvaluationError(f'alignment needs two (N, 3) point sets, got {src.shape} and '
                              f'{dst.shape}')
    if len(src) < 3:
        raise EvaluationError(f'alignment needs at least 3 poses, got {len(src)}')
    mu_src, mu_dst = src.mean(axis=0), dst.mean(axis=0)
    src_c, dst_c = src - mu_src, dst - mu_dst
    var_src = np.mean(np.sum(src_c ** 2, axis=1))
    covariance = dst_c.T @ src_c / len(src)
    U, d, Vt = np.linalg.svd(covariance)
    if not var_src > 1e-12:
        # A straight line is fine (the roll about it does not change the error); a point is not.
        raise EvaluationError('alignment is degenerate: all estimated positions coincide')
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2, 2] = -1.0  # reflection -> the closest proper rotation
    R = U @ S @ Vt
    s = float(np.trace(np.diag(d) @ S) / var_src) if with_scale else 1.0
    t = mu_dst - s * R @ mu_src
    return R, t, s


def align(est, ref, method):
    """Align est onto ref ('se3', 'sim3' or 'none'); returns (aligned est, T_ref_est, scale)."""
    if method == 'none':
        return est, np.eye(4), 1.0
    if method not in ('se3', 'sim3'):
        raise EvaluationError(f'unknown alignment {method!r} (se3, sim3, none)')
    R, t, s = umeyama(est.positions, ref.positions, with_scale=method == 'sim3')
    T = make_transform(R, t)
    return est.transformed(T, scale=s), T, s
