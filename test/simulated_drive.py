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
Test-only helpers: a simulated drive with IMU and a ground-truth-plus-noise front end.

The front end here reads ground truth, so it lives in the tests and nothing the CLI, a config
file or the node can reach uses it.
"""

import dataclasses
from dataclasses import dataclass

from brightvo_core.config import BrightVOConfig
from brightvo_core.datasets.simulator.imu import simulate_imu
from brightvo_core.datasets.simulator.motion import car_drive
from brightvo_core.evaluation.consistency import nees
from brightvo_core.evaluation.trajectory import Trajectory
from brightvo_core.geometry import invert_transform, make_transform, so3_exp
from brightvo_core.pipeline import VioPipeline
from brightvo_core.types import ImageFrame, RelativePose
import numpy as np

_BLANK = np.zeros((2, 2), np.uint8)


class NoisyTruthFrontend:
    """
    Relative camera motion from ground truth with the error of a real learned front end.

    White rotation noise, translation noise of a floor plus a fraction of the step, and a
    slowly drifting scale error (a random walk per sqrt(s), clipped to +-scale_limit) that
    the reported covariance does not know about, as a network's own variance does not.
    """

    name = 'ground-truth-plus-noise'

    def __init__(self, poses_by_t_ns, T_body_cam, rot_sigma_rad=1e-3, trans_sigma_m=0.003,
                 trans_fraction=0.03, scale_walk_per_sqrt_s=0.01, scale_limit=0.05, seed=0,
                 drop=(), learned=False):
        self.poses = poses_by_t_ns
        self.T_body_cam = T_body_cam
        self.rot_sigma, self.trans_sigma = rot_sigma_rad, trans_sigma_m
        self.trans_fraction = trans_fraction
        self.scale_walk, self.scale_limit = scale_walk_per_sqrt_s, scale_limit
        self.scale_error = 0.0
        self.rng = np.random.default_rng(seed)
        self.drop = set(drop)
        self.learned = learned  # poses flagged as a network's (RelativePose.learned)

    def estimate(self, previous, current):
        if current.t_ns in self.drop:
            return None
        dt_s = (current.t_ns - previous.t_ns) * 1e-9
        self.scale_error = float(np.clip(
            self.scale_error + self.rng.normal(0, self.scale_walk * np.sqrt(dt_s)),
            -self.scale_limit, self.scale_limit))
        T_bc = self.T_body_cam
        T_body = invert_transform(self.poses[previous.t_ns]) @ self.poses[current.t_ns]
        T_cam = invert_transform(T_bc) @ T_body @ T_bc
        step = T_cam[:3, 3]
        trans_sigma = np.hypot(self.trans_sigma, self.trans_fraction * np.linalg.norm(step))
        noisy = make_transform(so3_exp(self.rng.normal(0, self.rot_sigma, 3)) @ T_cam[:3, :3],
                               (1 + self.scale_error) * step
                               + self.rng.normal(0, trans_sigma, 3))
        cov = np.diag([self.rot_sigma ** 2] * 3 + [trans_sigma ** 2] * 3)
        return RelativePose(previous.t_ns, current.t_ns, noisy, cov, learned=self.learned)


@dataclass
class Drive:
    """A simulated drive: truth at camera times, IMU samples and image stand-ins."""

    motion: object
    frame_t_ns: np.ndarray
    truth: dict
    imu: list
    imu_truth: object

    def frames(self):
        return [ImageFrame(int(t), _BLANK) for t in self.frame_t_ns]

    def until(self, t_s):
        """Return the same drive, cut at t_s seconds."""
        end = int(t_s * 1e9)
        return Drive(self.motion, self.frame_t_ns[self.frame_t_ns < end], self.truth,
                     [s for s in self.imu if s.t_ns < end], self.imu_truth)

    def events(self):
        """IMU samples and frames merged in time order, as a bag would deliver them."""
        items = [(s.t_ns, 0, s) for s in self.imu] + [(f.t_ns, 1, f) for f in self.frames()]
        return [item for _, _, item in sorted(items, key=lambda x: (x[0], x[1]))]


def make_drive(config, duration_s=60.0, seed=1, camera_hz=10.0, imu_hz=200.0,
               gyro_bias=(0.01, -0.02, 0.015), accel_bias=(0.05, -0.03, 0.02), noise=True,
               still_start_s=2.0):
    motion = car_drive(duration_s, seed=seed, still_start_s=still_start_s)
    imu, imu_truth = simulate_imu(motion, config.imu, imu_hz, config.extrinsics.T_body_imu,
                                  seed=seed + 100, initial_gyro_bias_rad_s=gyro_bias,
                                  initial_accel_bias_m_s2=accel_bias, noise=noise)
    # frames start after a second of IMU, so a still start can be detected
    frame_t = np.arange(int(1e9), int(duration_s * 1e9) - 1, int(1e9 / camera_hz),
                        dtype=np.int64)
    samples = motion.sample(frame_t / 1e9)
    truth = {int(t): T for t, T in zip(frame_t, samples.T_world_body, strict=True)}
    return Drive(motion, frame_t, truth, imu, imu_truth)


def run_pipeline(pipeline, drive):
    """Feed the drive through the pipeline; returns {t_ns: StateEstimate}."""
    from brightvo_core.types import ImuSample

    states = {}
    for item in drive.events():
        if isinstance(item, ImuSample):
            pipeline.add_imu(item)
        else:
            for state in pipeline.add_image(item):
                states[state.t_ns] = state
    return states


def learned_drive(backend, seed, scale_walk_per_sqrt_s=0.0, scale_error=0.0,
                  frontend_type=NoisyTruthFrontend):
    """
    Fuse a 30 s drive with IMU and a network's poses (learned) whose scale errs.

    ``backend``: BackendConfig fields to change. The scale error starts at ``scale_error``
    and walks by ``scale_walk_per_sqrt_s`` within +-0.3. Returns the pipeline, the drive
    and the states.
    """
    config = BrightVOConfig()
    config = dataclasses.replace(config, backend=dataclasses.replace(config.backend,
                                                                     **backend))
    drive = make_drive(config, 30.0, seed=seed)
    frontend = frontend_type(drive.truth, config.extrinsics.T_body_cam, seed=seed,
                             scale_walk_per_sqrt_s=scale_walk_per_sqrt_s, scale_limit=0.3,
                             learned=True)
    frontend.scale_error = scale_error
    pipeline = VioPipeline(config, frontend)
    return pipeline, drive, run_pipeline(pipeline, drive)


def position_error_and_nees(states, drive):
    """Return the position errors' RMS and their mean NEES against the drive's truth."""
    stamps = sorted(states)
    est = Trajectory(np.stack([states[t].T_world_body for t in stamps]), stamps)
    ref = Trajectory(np.stack([drive.truth[t] for t in stamps]), stamps)
    result = nees(est, [states[t].pose_covariance_ros for t in stamps], ref, 1000)
    rms = float(np.sqrt(np.mean(np.sum(result.position_error_m ** 2, axis=1))))
    return rms, result.summary()['nees_position_mean']
