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
Make the example trajectory pair in this folder (run from the project root).

A 60 s drive at 10 Hz of straights and 150-degree turns (ground truth) and an odometry-like
estimate of it: integrated relative motions with 1.5 % scale error, a small yaw-rate bias and
noise.
Deterministic, so the files in the repository are exactly what this script writes.
"""

from pathlib import Path

from brightvo_core.evaluation.trajectory import Trajectory, write_tum
from brightvo_core.geometry import make_transform, relative_transform, so3_exp
import numpy as np

HERE = Path(__file__).resolve().parent


def ground_truth(n=600, dt_s=0.1):
    speed_m_s, poses, T = 8.0, [], np.eye(4)
    for i in range(n):
        poses.append(T.copy())
        yaw_rate = 0.35 if (i // 75) % 2 == 1 else 0.0  # straight, turn, straight, ...
        step = make_transform(so3_exp([0.0, 0.0, yaw_rate * dt_s]), [speed_m_s * dt_s, 0, 0])
        T = T @ step
    stamps = 1_000_000_000 + np.arange(n, dtype=np.int64) * int(dt_s * 1e9)
    return Trajectory(np.stack(poses), stamps)


def drifting_estimate(gt, seed=7):
    rng = np.random.default_rng(seed)
    poses, T = [gt.poses[0]], gt.poses[0]
    for i in range(1, len(gt)):
        step = relative_transform(gt.poses[i - 1], gt.poses[i])
        noisy = make_transform(so3_exp(rng.normal(0, 0.0005, 3) + [0, 0, 0.0002]) @ step[:3, :3],
                               1.015 * step[:3, 3] + rng.normal(0, 0.01, 3))
        T = T @ noisy
        poses.append(T)
    return Trajectory(np.stack(poses), gt.stamps_ns)


if __name__ == '__main__':
    gt = ground_truth()
    write_tum(gt, HERE / 'loop_gt.tum')
    write_tum(drifting_estimate(gt), HERE / 'loop_est.tum')
    print(f'wrote {HERE / "loop_gt.tum"} and {HERE / "loop_est.tum"} ({len(gt)} poses)')
