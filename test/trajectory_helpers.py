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

"""Synthetic trajectories for metric tests."""

from brightvo_core.evaluation.trajectory import Trajectory
from brightvo_core.geometry import make_transform, so3_exp
import numpy as np


def drive(n=400, step_m=1.0, yaw_per_step=0.0, dt_ns=100_000_000, t0_ns=0):
    """Return a planar drive of n poses, step_m apart, turning yaw_per_step rad per step."""
    poses, T = [], np.eye(4)
    for _ in range(n):
        poses.append(T.copy())
        T = T @ make_transform(so3_exp([0, 0, yaw_per_step]), [step_m, 0, 0])
    return Trajectory(np.stack(poses), t0_ns + np.arange(n, dtype=np.int64) * dt_ns)


def wiggly(n=300, seed=0):
    """Return a non-planar 3-D path, so alignments are well determined."""
    rng = np.random.default_rng(seed)
    poses, T = [], np.eye(4)
    for _ in range(n):
        poses.append(T.copy())
        T = T @ make_transform(so3_exp(rng.normal(0, 0.05, 3)), [1.0, *rng.normal(0, 0.2, 2)])
    return Trajectory(np.stack(poses), np.arange(n, dtype=np.int64) * 50_000_000)
