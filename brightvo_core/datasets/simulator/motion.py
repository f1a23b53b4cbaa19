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
Car-like motion with exact derivatives: the ground truth every simulated sensor is made from.

Speed, yaw, pitch and roll are each a constant plus a sum of quintic smooth steps, so values,
rates and accelerations are analytic and continuous. The car does not slip sideways: the world
velocity is R_world_body [v, 0, 0]. Position is the integral of that velocity on a 1 kHz grid
(error far below a micrometre per minute), so images, IMU and poses all agree.
"""

from dataclasses import dataclass

import numpy as np

GRAVITY_WORLD_M_S2 = np.array([0.0, 0.0, -9.81])  # REP-103 world: z up
_GRID_DT_S = 1e-3


def smoothstep(x):
    """Quintic 0 -> 1 step on [0, 1] and its first two derivatives (zero at both ends)."""
    x = np.clip(x, 0.0, 1.0)
    return (x ** 3 * (10 - 15 * x + 6 * x * x), 30 * x * x * (1 - x) ** 2,
            60 * x * (1 - x) * (1 - 2 * x))


class SmoothProfile:
    """A scalar of time: ``base`` plus smooth steps (start_s, duration_s, change)."""

    def __init__(self, base=0.0, steps=()):
        self.base = float(base)
        self.steps = [(float(t0), float(d), float(c)) for t0, d, c in steps]

    def add(self, start_s, duration_s, change):
        self.steps.append((float(start_s), float(duration_s), float(change)))

    def evaluate(self, t_s):
        """
        Return (value, first derivative, second derivative) at times t_s (array).

        Each step is evaluated only where it is changing; after it, its full change enters
        through one cumulative sum. Linear in steps + times, so an hour-long drive (thousands
        of steps, millions of grid times) takes seconds, not an hour.
        """
        t = np.asarray(t_s, dtype=float)
        flat = t.ravel()
        order = np.argsort(flat, kind='stable')
        ts = flat[order]
        value, rate, accel = np.zeros_like(ts), np.zeros_like(ts), np.zeros_like(ts)
        done = np.zeros(len(ts) + 1)  # changes of the steps that are over, by first index
        for t0, duration, change in self.steps:
            lo = np.searchsorted(ts, t0, 'left')
            hi = np.searchsorted(ts, t0 + duration, 'right')
            s, ds, dds = smoothstep((ts[lo:hi] - t0) / duration)
            value[lo:hi] += change * s
            rate[lo:hi] += change * ds / duration
            accel[lo:hi] += change * dds / duration ** 2
            done[hi] += change
        value += self.base + np.cumsum(done)[:-1]
        out = []
        for sorted_values in (value, rate, accel):
            unsorted = np.empty_like(sorted_values)
            unsorted[order] = sorted_values
            out.append(unsorted.reshape(t.shape))
        return tuple(out)

    def value_at(self, t_s):
        return float(self.evaluate(np.array([t_s]))[0][0])


@dataclass(frozen=True)
class MotionSamples:
    """Ground truth at N times: poses, world velocity and acceleration, body angular rate."""

    t_s: np.ndarray
    T_world_body: np.ndarray
    velocity_world_m_s: np.ndarray
    accel_world_m_s2: np.ndarray
    omega_body_rad_s: np.ndarray
    omega_dot_body_rad_s2: np.ndarray


def rotation_zyx(yaw, pitch, roll):
    """R = Rz(yaw) Ry(pitch) Rx(roll) for arrays of angles -> (N, 3, 3)."""
    cy, sy, cp, sp, cr, sr = (np.cos(yaw), np.sin(yaw), np.cos(pitch), np.sin(pitch),
                              np.cos(roll), np.sin(roll))
    R = np.empty(np.shape(yaw) + (3, 3))
    R[..., 0, 0] = cy * cp
    R[..., 0, 1] = cy * sp * sr - sy * cr
    R[..., 0, 2] = cy * sp * cr + sy * sr
    R[..., 1, 0] = sy * cp
    R[..., 1, 1] = sy * sp * sr + cy * cr
    R[..., 1, 2] = sy * sp * cr - cy * sr
    R[..., 2, 0] = -sp
    R[..., 2, 1] = cp * sr
    R[..., 2, 2] = cp * cr
    return R


def body_rates_zyx(pitch, roll, yaw_rate, pitch_rate, roll_rate):
    """Body angular velocity of ZYX Euler angles and their rates -> (N, 3)."""
    sp, cp, sr, cr = np.sin(pitch), np.cos(pitch), np.sin(roll), np.cos(roll)
    return np.stack([roll_rate - yaw_rate * sp,
                     pitch_rate * cr + yaw_rate * cp * sr,
                     -pitch_rate * sr + yaw_rate * cp * cr], axis=-1)


class CarMotion:
    """Speed and attitude profiles of a drive, sampled into MotionSamples at any times."""

    def __init__(self, speed, yaw, pitch, roll, duration_s, start_xyz=(0.0, 0.0, 0.0)):
        self.speed, self.yaw, self.pitch, self.roll = speed, yaw, pitch, roll
        self.duration_s = float(duration_s)
        grid_t = np.arange(0.0, self.duration_s + 2 * _GRID_DT_S, _GRID_DT_S)
        grid_v = self._velocity(grid_t)
        steps = 0.5 * (grid_v[1:] + grid_v[:-1]) * _GRID_DT_S
        self._grid_p = np.concatenate([[np.asarray(start_xyz, float)],
                                       np.asarray(start_xyz, float) + np.cumsum(steps, axis=0)])

    def _angles(self, t):
        return [p.evaluate(t) for p in (self.yaw, self.pitch, self.roll)]

    def _velocity(self, t):
        (yaw, _, _), (pitch, _, _), (roll, _, _) = self._angles(t)
        v, _, _ = self.speed.evaluate(t)
        return rotation_zyx(yaw, pitch, roll)[..., :, 0] * v[..., None]

    def _omega(self, t):
        (_, yr, _), (pitch, pr, _), (roll, rr, _) = self._angles(t)
        return body_rates_zyx(pitch, roll, yr, pr, rr)

    def sample(self, t_s):
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        if t.min() < 0 or t.max() > self.duration_s + _GRID_DT_S:
            raise ValueError(f'times must lie in [0, {self.duration_s}] s')
        (yaw, _, _), (pitch, _, _), (roll, _, _) = self._angles(t)
        R = rotation_zyx(yaw, pitch, roll)
        v, v_dot, _ = self.speed.evaluate(t)
        omega = self._omega(t)
        forward = R[..., :, 0]
        # d/dt (R v e1) = R (omega x v e1 + v_dot e1)
        accel_body = np.cross(omega, np.stack([v, 0 * v, 0 * v], axis=-1))
        accel_body[:, 0] += v_dot
        accel_world = np.einsum('nij,nj->ni', R, accel_body)
        # angular acceleration by central difference: only the IMU lever arm needs it
        h = 1e-5
        omega_dot = (self._omega(t + h) - self._omega(t - h)) / (2 * h)
        T = np.tile(np.eye(4), (len(t), 1, 1))
        T[:, :3, :3] = R
        T[:, :3, 3] = self._positions(t)
        return MotionSamples(t, T, forward * v[:, None], accel_world, omega, omega_dot)

    def _positions(self, t):
        k = np.minimum((t / _GRID_DT_S).astype(int), len(self._grid_p) - 2)
        t_k = k * _GRID_DT_S
        # trapezoid over the part-step from the grid point (at most 1 ms)
        return self._grid_p[k] + 0.5 * (self._velocity(t_k) + self._velocity(t)) * (
            t - t_k)[:, None]


def car_drive(duration_s=60.0, seed=1, still_start_s=2.0, max_speed_m_s=12.0):
    """
    Plan a car drive: a still start, then accelerations, cruising, turns, stops and hills.

    Deterministic for a seed. Turns (45-90 deg) happen only at speed, after slowing down;
    stops last 2-5 s; pitch follows gentle hills (+-2 deg) and roll leans into turns a little.
    """
    rng = np.random.default_rng(seed)
    speed, yaw = SmoothProfile(0.0), SmoothProfile(rng.uniform(-np.pi, np.pi))
    pitch, roll = SmoothProfile(0.0), SmoothProfile(0.0)
    t, v = still_start_s, 0.0
    while t < duration_s:
        if v < 1.0:  # start off
            target = rng.uniform(0.5, 1.0) * max_speed_m_s
            ramp = max(2.0, target / 2.0)
            speed.add(t, ramp, target - v)
            t, v = t + ramp, target
            continue
        choice = rng.choice(['cruise', 'turn', 'stop', 'speed'], p=[0.3, 0.35, 0.15, 0.2])
        if choice == 'cruise':
            t += rng.uniform(2.0, 6.0)
        elif choice == 'turn':
            slow = min(v, rng.uniform(4.0, 7.0))
            speed.add(t, 2.0, slow - v)
            angle = rng.choice([-1, 1]) * np.radians(rng.uniform(45, 90))
            duration = rng.uniform(3.0, 5.0)
            yaw.add(t + 1.5, duration, angle)
            lean = -np.sign(angle) * np.radians(0.8)
            roll.add(t + 1.5, duration / 2, lean)
            roll.add(t + 1.5 + duration / 2, duration / 2, -lean)
            back = min(max_speed_m_s, slow + rng.uniform(2.0, 5.0))
            speed.add(t + 1.5 + duration, 2.5, back - slow)
            t, v = t + 1.5 + duration + 2.5, back
        elif choice == 'stop':
            braking = max(2.5, v / 2.5)
            speed.add(t, braking, -v)
            t, v = t + braking + rng.uniform(2.0, 5.0), 0.0
        else:
            target = rng.uniform(0.4, 1.0) * max_speed_m_s
            speed.add(t, 3.0, target - v)
            hill = np.radians(rng.uniform(-2.0, 2.0))
            pitch.add(t, 4.0, hill)
            pitch.add(t + 6.0, 4.0, -hill)
            t, v = t + 10.0, target
    return CarMotion(speed, yaw, pitch, roll, duration_s)
