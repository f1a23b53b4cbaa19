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
Visual-inertial alignment: the first state of one camera + IMU that start while moving.

One camera sees motion only up to scale, and a moving start gives the IMU no rest to take
gravity from: a steady acceleration reads like a tilt. So the first seconds of feature tracks
are buffered and the start solved from them, in the spirit of VINS-Mono:

1. structure up to scale: with the gyro's rotations, a track's point lies on every ray that
   sees it, linear in the camera centres and the points; the centres (points eliminated per
   point, a Schur complement) are the least-squares null vector;
2. a visual-inertial bundle adjustment over the window (projection factors with a Huber
   kernel, CombinedImuFactors, a prior fixing position and yaw only), started from that
   structure at several speeds and two tilts, as its cost has more than one valley;
3. the lowest solution is taken when it is observable and repeatable: the newest velocity's
   marginal is tight, no other start ends at another speed for a similar cost, and the
   previous try (half a second before, less data) found the same speed where they overlap.
   Otherwise the window grows (then slides) and the next try comes half a second later.

Why not a linear solve for scale, gravity and velocity on top of step 1 (VINS-Mono's way):
the scale is in the second differences of the centres, and on a car's straight drive 0.1 %
of error in them (1 cm in 10 m) sent that solve to zero scale with a tilted gravity, a
solution the IMU cannot tell from the truth. The bundle adjustment weighs the structure's
own uncertainty. What it cannot do is see scale at a constant velocity: a steady cruise waits
until the car speeds up, slows down or turns (``benchmarks/moving_start.py`` measures it).
"""

from dataclasses import dataclass
import itertools
import logging

from brightvo_core.backend.initialisation import (
    gravity_aligned_rotation,
    InitialState,
    start_jacobian,
)
from brightvo_core.imu.buffer import ImuSegment
from brightvo_core.imu.preintegration import preintegrate
import gtsam
from gtsam.symbol_shorthand import B, L, V, X
import numpy as np

LOG = logging.getLogger(__name__)
_MIN_OBSERVATIONS = 3       # frames that see a track before its point is in the solve
_MAX_POINTS = 120           # the longest tracks; the adjustment's cost grows with them
_MIN_POINTS = 10
_OUTLIER_SIGMAS = 3.0
_POINT_PRIOR_SIGMA_M = 100.0
# a converged window costs 2-4 per projection (0.25 px is the landmarks' optimistic noise);
# far more is a start that ended in the wrong valley
_MAX_COST_PER_PROJECTION = 10.0
_START_SPEEDS_M_S = (1.5, 6.0, 20.0)
_SAME_COST = 10.0           # two solutions whose costs differ by less are both plausible
_SAME_SPEED = 0.1           # ... unless their speeds agree to this share
# the aligner runs only when the camera moved, so a solution at rest is the collapse (scene
# and speed shrunk to nothing, a steady speed read as a tilt), however tight its marginal
_MIN_SPEED_M_S = 0.3
_RETRY_S = 0.5              # between tries: each costs a few tenths of a second of CPU
# between tries a while after the pipeline gave up and started rough: a cruise may not solve
# for minutes, and tries every _RETRY_S would take up to a core for as long. Not at once:
# the 60 s drives' four give-ups solved 3-5 s later, and tries every 2 s from the give-up
# on solved 1.5-3.5 s later still and left 5-55 % more ATE (session 24)
_SLOW_RETRY_S = 2.0
_SOLVED_FRAMES = 20
_START_TILT_SIGMA_RAD = 0.3
_START_GYRO_BIAS_SIGMA_RAD_S = 0.05
# marginals assume the model is exact; the tracks' errors are not white. Session 23, with the
# joint covariance, one camera's moving starts (ATE median / mean): the 20 s bags cut at 2-10
# and 12 s, 1.01 / 1.69 m at 2, 0.81 / 1.35 at 1.5, 0.70 / 1.13 at 1 (2.24 / 2.57 at 3); the
# 60 s drives of seeds 1-4 cut at 5 / 13 / 21 / 37 s, 1.78 / 2.99 %, 1.74 / 2.64, 1.95 / 2.60
_INFLATION = 1.5
_KEY_DIMS = {'x': 6, 'v': 3, 'b': 6, 'l': 3}  # tangent size of each kind of variable


@dataclass(frozen=True)
class AlignmentFrame:
    """One buffered frame: its tracks and the IMU since the frame before."""

    t_ns: int
    tracked: object            # a TrackedFrame (rectified points)
    segment: object = None     # ImuSegment from the frame before (None for the first)


@dataclass(frozen=True)
class Alignment:
    """A solved window: the start it gives and the figures it was judged by."""

    initial: InitialState
    speed_m_s: float
    velocity_sigma_m_s: float      # largest axis of the newest velocity's marginal
    cost: float
    rival_speed_m_s: float         # the best other start ending elsewhere (nan: none)
    rival_cost: float
    points: int
    t_ns: int                      # of the newest frame (where the start would be)


class InertialAligner:
    """Buffers frames (``add``) until ``solve`` finds the start observable; see the docstring."""

    def __init__(self, backend, pim_params, landmarks, T_body_imu):
        """``landmarks``: the LandmarkWindow, for the camera (K, body_cam) and pixel noise."""
        self.backend = backend
        self.pim_params = pim_params
        self.R_body_imu = np.asarray(T_body_imu, float)[:3, :3]
        K = landmarks.K
        self.K_inv = np.linalg.inv(K)
        self.focal_px = float(K[0, 0])
        self.calibration = gtsam.Cal3_S2(K[0, 0], K[1, 1], 0.0, K[0, 2], K[1, 2])
        self.body_cam = landmarks.body_cam
        T_bc = self.body_cam.matrix()
        self.R_bc, self.t_bc = T_bc[:3, :3], T_bc[:3, 3]
        self.pixel_sigma_px = landmarks.config.pixel_sigma_px
        self.huber_k = landmarks.config.huber_k
        self.frames = []
        self.first_ns = None   # when buffering began (not moved by sliding)
        self._tried_ns = None
        self._slow_from_ns = None  # tries every _SLOW_RETRY_S from then on (retry_slowly)
        self._projections = 0  # in the last try's graph
        self._used = []        # the frames of the try being solved (_frames_to_solve)
        self.tries = 0
        self.last = None       # the last Alignment tried (accepted or not), for diagnostics

    def clear(self):
        self.frames = []
        self.first_ns = None
        self._tried_ns = None
        self._slow_from_ns = None
        self.last = None

    def retry_slowly(self, after_s):
        """Try every _SLOW_RETRY_S from ``after_s`` after the newest frame (until ``clear``)."""
        self._slow_from_ns = self.frames[-1].t_ns + round(after_s * 1e9)

    @property
    def span_s(self):
        return (self.frames[-1].t_ns - self.frames[0].t_ns) * 1e-9 if self.frames else 0.0

    @property
    def waited_s(self):
        return 0.0 if self.first_ns is None else (self.frames[-1].t_ns - self.first_ns) * 1e-9

    def add(self, frame):
        """Append an AlignmentFrame (consecutive to the last one) and slide the window."""
        if self.first_ns is None:
            self.first_ns = frame.t_ns
        self.frames.append(frame)
        window_ns = self.backend.vi_align_window_s * 1e9
        while len(self.frames) > 2 and self.frames[-1].t_ns - self.frames[1].t_ns >= window_ns:
            self.frames.pop(0)
        first = self.frames[0]
        if first.segment is not None:  # the oldest frame's link to its predecessor is gone
            self.frames[0] = AlignmentFrame(first.t_ns, first.tracked)

    def solve(self):
        """Return the newest frame's InitialState once the window solves; None until then."""
        newest = self.frames[-1].t_ns
        slow = self._slow_from_ns is not None and newest >= self._slow_from_ns
        retry_s = _SLOW_RETRY_S if slow else _RETRY_S
        if self.span_s < self.backend.vi_align_min_window_s or (
                self._tried_ns is not None and newest - self._tried_ns < retry_s * 1e9):
            return None
        self._tried_ns = newest
        self.tries += 1
        self._used = self._frames_to_solve()
        zero = gtsam.imuBias.ConstantBias()
        pims = [preintegrate(f.segment, self.pim_params, zero) for f in self._used[1:]]
        rotations = [np.eye(3)]
        for pim in pims:
            rotations.append(rotations[-1] @ pim.deltaRij().matrix())
        tracks = self._observations(rotations)
        structure = _structure(tracks, rotations, len(self._used))
        if structure is None:
            LOG.debug('alignment over %.1f s: no structure from %d tracks', self.span_s,
                      len(tracks))
            return None
        return self._judge(self._adjust_from_each_start(pims, rotations, *structure))

    def _frames_to_solve(self):
        """
        At most _SOLVED_FRAMES of the window, evenly spread (their IMU segments joined).

        The adjustment's cost grows with the frames, and 10 Hz over 3 s holds more than the
        scale needs. The newest frame and the last try's newest are always among them.
        """
        frames = self.frames
        stride = -(-len(frames) // _SOLVED_FRAMES)
        keep = set(range(0, len(frames), stride)) | {len(frames) - 1}
        if self.last is not None:
            keep |= {k for k, f in enumerate(frames) if f.t_ns == self.last.t_ns}
        used, samples = [], []
        for k, frame in enumerate(frames):
            if frame.segment is not None:
                samples += list(frame.segment.samples[1 if samples else 0:])
            if k in keep:
                segment = None if not used else ImuSegment(used[-1].t_ns, frame.t_ns,
                                                           tuple(samples))
                used.append(AlignmentFrame(frame.t_ns, frame.tracked, segment))
                samples = list(frame.segment.samples[-1:]) if frame.segment else []
        return used

    def _observations(self, rotations):
        """Track id -> [(frame index, unit ray in first-body axes, angle sigma)], long tracks."""
        tracks = {}
        for k, frame in enumerate(self._used):
            tracked = frame.tracked
            rays = np.column_stack([tracked.points, np.ones(len(tracked))]) @ self.K_inv.T
            rays = rays @ (rotations[k] @ self.R_bc).T
            rays /= np.linalg.norm(rays, axis=1, keepdims=True)
            sigma = self.pixel_sigma_px * tracked.darkness / self.focal_px
            for track_id, ray in zip(tracked.ids.tolist(), rays, strict=True):
                tracks.setdefault(track_id, []).append((k, ray, sigma))
        long = sorted((t for t in tracks.items() if len(t[1]) >= _MIN_OBSERVATIONS),
                      key=lambda t: -len(t[1]))
        return dict(long[:_MAX_POINTS])

    def _adjust_from_each_start(self, pims, rotations, centres, points, tracks):
        """([(cost, newest speed, values, graph)] from each start speed, best first, points)."""
        up_imu = np.mean([s.accel_m_s2 for f in self._used[1:] for s in f.segment.samples],
                         axis=0)
        R_world_b0 = gravity_aligned_rotation(self.R_body_imu @ up_imu)  # tilt: a first guess
        base = self._graph(pims, R_world_b0, tracks)
        self._projections = base.size() - 2 - len(pims)
        n = len(self._used)
        solutions = []
        for speed, R_accel in itertools.product(_START_SPEEDS_M_S, (None, R_world_b0)):
            scale = min(speed, self.backend.max_speed_m_s) * self.span_s / max(
                np.linalg.norm(centres[-1]), 1e-9)
            values = self._start(scale, pims, rotations, centres, points, R_accel)
            graph = self._point_priors(base, values, points)
            params = gtsam.LevenbergMarquardtParams()
            params.setMaxIterations(self.backend.vi_align_max_iterations)
            try:
                result = gtsam.LevenbergMarquardtOptimizer(graph, values, params).optimize()
            except RuntimeError as err:  # an indeterminate system from a bad start
                LOG.debug('alignment from %.0f m/s failed: %s', speed, str(err).splitlines()[0])
                continue
            speed_now = float(np.linalg.norm(result.atVector(V(n - 1))))
            solutions.append((graph.error(result), speed_now, result, graph))
        return sorted(solutions, key=lambda s: s[0]), len(tracks)

    def _graph(self, pims, R_world_b0, tracks):
        """Build the window's factors: gauge and bias priors, IMU, projections."""
        b = self.backend
        graph = gtsam.NonlinearFactorGraph()
        # world: origin and yaw at the first body; roll and pitch free to follow gravity
        graph.add(gtsam.PriorFactorPose3(X(0), gtsam.Pose3(gtsam.Rot3(R_world_b0), np.zeros(3)),
                                         gtsam.noiseModel.Diagonal.Sigmas(np.array(
                                             [_START_TILT_SIGMA_RAD, _START_TILT_SIGMA_RAD,
                                              b.prior_yaw_sigma_rad,
                                              *[b.prior_position_sigma_m] * 3]))))
        graph.add(gtsam.PriorFactorConstantBias(B(0), gtsam.imuBias.ConstantBias(),
                                                gtsam.noiseModel.Diagonal.Sigmas(np.array(
                                                    [b.prior_accel_bias_sigma_m_s2] * 3
                                                    + [_START_GYRO_BIAS_SIGMA_RAD_S] * 3))))
        for k, pim in enumerate(pims):
            graph.add(gtsam.CombinedImuFactor(X(k), V(k), X(k + 1), V(k + 1), B(k), B(k + 1),
                                              pim))
        for k, frame in enumerate(self._used):
            tracked = frame.tracked
            noise = gtsam.noiseModel.Robust.Create(
                gtsam.noiseModel.mEstimator.Huber.Create(self.huber_k),
                gtsam.noiseModel.Isotropic.Sigma(2, self.pixel_sigma_px * tracked.darkness))
            for track_id, uv in zip(tracked.ids.tolist(), tracked.points, strict=True):
                if track_id in tracks:
                    graph.add(gtsam.GenericProjectionFactorCal3_S2(
                        np.asarray(uv, float), noise, X(k), L(track_id), self.calibration,
                        False, False, self.body_cam))
        return graph

    def _start(self, scale, pims, rotations, centres, points, R_accel=None):
        """
        Return the window's values for one scale of the structure.

        Two kinds of start: velocities and gravity that fit the IMU best at that scale
        (linear), so that the start's tilt agrees with its speed; or (``R_accel``, world from
        first-body axes) the accelerometer's mean tilt with velocities by differences. On a
        synthetic turning drive only the first found the truth's valley; on the simulated
        day drive the first failed to converge from every speed in some windows.
        """
        n = len(self._used)
        body = [scale * centres[k] + self.t_bc - rotations[k] @ self.t_bc for k in range(n)]
        if R_accel is None:
            velocities, gravity = _fit_imu(body, rotations, pims)
            R = gravity_aligned_rotation(-gravity)
        else:
            R = R_accel
            velocities = [(body[min(k + 1, n - 1)] - body[max(k - 1, 0)]) / (
                (self._used[min(k + 1, n - 1)].t_ns - self._used[max(k - 1, 0)].t_ns)
                * 1e-9) for k in range(n)]
        values = gtsam.Values()
        for k in range(n):
            values.insert(X(k), gtsam.Pose3(gtsam.Rot3(R @ rotations[k]), R @ body[k]))
            values.insert(V(k), R @ velocities[k])
            values.insert(B(k), gtsam.imuBias.ConstantBias())
        for track_id, point in points.items():
            values.insert(L(track_id), R @ (scale * point + self.t_bc))
        return values

    @staticmethod
    def _point_priors(graph, values, tracks):
        """
        Add weak priors on the points where they start (a copy of the graph).

        A point that goes behind a camera loses its projections' Jacobians, and without a
        prior it would be undetermined.
        """
        graph = gtsam.NonlinearFactorGraph(graph)
        noise = gtsam.noiseModel.Isotropic.Sigma(3, _POINT_PRIOR_SIGMA_M)
        for track_id in tracks:
            graph.add(gtsam.PriorFactorPoint3(L(track_id), values.atPoint3(L(track_id)), noise))
        return graph

    def _judge(self, adjusted):
        """Return the best solution's InitialState when it is observable, else None."""
        solutions, points = adjusted
        if not solutions:
            LOG.debug('alignment over %.1f s: no start converged', self.span_s)
            return None
        cost, speed, result, graph = solutions[0]
        rival = next(((c, s) for c, s, _, _ in solutions[1:]
                      if abs(s - speed) > _SAME_SPEED * max(speed, 1.0)), (np.nan, np.nan))
        agrees = self._agrees_with_last_try(result)
        b = self.backend
        n = len(self._used)
        ok = (agrees and speed >= _MIN_SPEED_M_S and not rival[0] - cost < _SAME_COST
              and cost <= _MAX_COST_PER_PROJECTION * self._projections)
        velocity_sigma, initial = np.nan, None
        if ok:  # the marginals last: a QR of the whole window, a third of a try's time
            try:  # in the order of a state's tangent (start_jacobian's)
                joint = _marginal(graph, result, [X(n - 1), V(n - 1), B(n - 1)])
            except np.linalg.LinAlgError:
                LOG.debug('alignment over %.1f s: no marginals', self.span_s)
                return None
            velocity_sigma = float(np.sqrt(np.linalg.eigvalsh(joint[6:9, 6:9]).max()))
            ok = velocity_sigma <= b.vi_align_max_velocity_sigma_m_s
            initial = self._initial_state(result, velocity_sigma, joint)
        self.last = Alignment(initial, speed, velocity_sigma, cost, rival[1], rival[0], points,
                              self._used[-1].t_ns)
        LOG.info('alignment over %.1f s: speed %.2f m/s +- %.3f, cost %.1f (rival %.2f m/s at '
                 '%.1f), %d points, %s the last try: %s', self.span_s, speed, velocity_sigma,
                 cost, rival[1], rival[0], points, 'agrees with' if agrees else 'not as',
                 'taken' if ok else 'not yet')
        return initial if ok else None

    def _initial_state(self, result, velocity_sigma, joint):
        """
        Return the newest frame's state of a solution, with its inflated joint covariance.

        Jointly: a moving start cannot tell a tilt from an accelerometer bias, nor either
        from a wrong speed, but it knows their combination well; the separate sigmas lost that
        (the smoother then moved tilt and bias apart by degrees within seconds).
        """
        n = len(self._used)
        pose = result.atPose3(X(n - 1))
        bias = result.atConstantBias(B(n - 1))
        R_window = pose.rotation().matrix()
        velocity_world = result.atVector(V(n - 1))
        R_world_body = gravity_aligned_rotation(R_window.T @ [0.0, 0.0, 1.0])
        velocity_body = R_window.T @ velocity_world
        M = start_jacobian(R_window, velocity_world)
        covariance = _INFLATION ** 2 * M @ joint @ M.T
        tilt_sigma = float(np.sqrt(covariance[:2, :2].diagonal().max()))
        return InitialState(
            R_world_body, R_world_body @ velocity_body, bias.gyroscope(), bias.accelerometer(),
            False, tilt_sigma, _INFLATION * velocity_sigma,
            float(np.sqrt(covariance[8:, 8:].diagonal().max())), covariance)

    def _agrees_with_last_try(self, result):
        """
        Whether this solution's speed at the last try's newest frame is what that try found.

        The same state solved twice, the second time with more data, must agree; on the
        simulated night drive one window alone ended at 1.7 m/s (5.8 true) with every other
        test passed.
        """
        last = self.last
        if last is None:
            return False
        k = next((k for k, f in enumerate(self._used) if f.t_ns == last.t_ns), None)
        if k is None:
            return False
        then = float(np.linalg.norm(result.atVector(V(k))))
        return abs(then - last.speed_m_s) <= _SAME_SPEED * max(last.speed_m_s, 1.0)


def _fit_imu(positions, rotations, pims):
    """
    Velocities and gravity (first-body axes) that best explain the IMU given the positions.

    Per interval: -v_k - g dt/2 = (R_k dp - (p_k+1 - p_k)) / dt and v_k+1 - v_k - g dt =
    R_k dv, linear, unweighted (both in m/s).
    """
    n = len(positions)
    A = np.zeros((6 * (n - 1), 3 * n + 3))
    y = np.zeros(6 * (n - 1))
    eye = np.eye(3)
    for k, pim in enumerate(pims):
        dt, R = pim.deltaTij(), rotations[k]
        rows = slice(6 * k, 6 * k + 3)
        A[rows, 3 * k:3 * k + 3] = -eye
        A[rows, -3:] = -0.5 * dt * eye
        y[rows] = (R @ pim.deltaPij() - (positions[k + 1] - positions[k])) / dt
        rows = slice(6 * k + 3, 6 * k + 6)
        A[rows, 3 * k + 3:3 * k + 6] = eye
        A[rows, 3 * k:3 * k + 3] = -eye
        A[rows, -3:] = -dt * eye
        y[rows] = R @ pim.deltaVij()
    x = np.linalg.lstsq(A, y, rcond=None)[0]
    return x[:-3].reshape(n, 3), x[-3:]


def _marginal(graph, values, keys):
    """
    Return the joint marginal covariance of ``keys``: a QR of the Jacobian, those keys last.

    GTSAM's Marginals use Cholesky, which calls this window (IMU information 1e10 beside
    points of 1e2) indeterminate; the trailing block of R is the keys' marginal information.
    """
    ordering = gtsam.Ordering()
    for key in values.keys():
        if key not in keys:
            ordering.push_back(key)
    for key in keys:
        ordering.push_back(key)
    A, _ = graph.linearize(values).jacobian(ordering)
    if A.shape[0] < A.shape[1]:
        raise np.linalg.LinAlgError('fewer rows than unknowns')
    tail = sum(_KEY_DIMS[chr(gtsam.Symbol(key).chr())] for key in keys)
    R_tail = np.linalg.qr(A, mode='r')[-tail:, -tail:]
    cov = np.linalg.inv(R_tail.T @ R_tail)
    if not np.all(np.isfinite(cov)):
        raise np.linalg.LinAlgError('singular marginal')
    return cov


def _perpendicular_basis(ray):
    """Two unit vectors perpendicular to a unit ray (rows); crosses by hand (numpy's are slow)."""
    x, y, z = ray
    a = np.array([0.0, z, -y]) if abs(x) < 0.9 else np.array([-z, 0.0, x])  # ray x e_x or e_y
    a /= np.sqrt(a @ a)
    return np.vstack([a, [y * a[2] - z * a[1], z * a[0] - x * a[2], x * a[1] - y * a[0]]])


def _structure(tracks, rotations, n):
    """
    Camera centres up to scale ((n, 3), c_0 = 0, |c_n| = 1), points, and the inlier tracks.

    Each ray k of a point P gives B (P - c_k) = 0 (B: two directions across the ray), weighted
    by its angle noise over the range; the first pass guesses every range equal, the second
    takes them from the first and leaves out the rays that miss by over 3 sigma.
    """
    centres, points = _null_vector(tracks, n, None)
    if centres is None:
        return None
    kept = {}
    for track_id, observations in tracks.items():
        if track_id not in points:
            continue
        good = [o for o in observations
                if _miss(points[track_id], centres[o[0]], o[1]) <= _OUTLIER_SIGMAS * o[2]]
        if len(good) >= _MIN_OBSERVATIONS:
            kept[track_id] = good
    centres, points = _null_vector(kept, n, (centres, points))
    return None if centres is None else (centres, points, kept)


def _miss(point, centre, ray):
    """Return the angle between a ray and the direction to its point (rad; pi behind)."""
    d = point - centre
    length = np.linalg.norm(d)
    if length < 1e-12:
        return np.pi
    return float(np.arccos(np.clip(ray @ d / length, -1.0, 1.0)))


def _null_vector(tracks, n, previous):
    """Return the centres and points minimising the weighted ray misses (newest at 1)."""
    size = 3 * (n - 1)  # c_1..c_n-1
    H = np.zeros((size, size))
    eliminated = {}
    for track_id, observations in tracks.items():
        H_cp, H_pp = np.zeros((size, 3)), np.zeros((3, 3))
        for k, ray, sigma in observations:
            distance = 1.0
            if previous is not None:
                centres, points = previous
                distance = max(np.linalg.norm(points[track_id] - centres[k]), 1e-6)
            B = _perpendicular_basis(ray)
            W = B.T @ B / (sigma * distance) ** 2
            H_pp += W
            if k > 0:
                where = slice(3 * (k - 1), 3 * k)
                H[where, where] += W
                H_cp[where] -= W
        if np.linalg.eigvalsh(H_pp)[0] <= 1e-9 * np.trace(H_pp):
            continue  # rays (nearly) parallel: no depth
        H_pp_inv = np.linalg.inv(H_pp)
        H -= H_cp @ H_pp_inv @ H_cp.T
        eliminated[track_id] = (H_cp, H_pp_inv)
    if len(eliminated) < _MIN_POINTS:
        return None, None
    _, vectors = np.linalg.eigh(H)
    newest = np.linalg.norm(vectors[-3:, 0])
    if newest < 1e-3:  # the newest camera did not move from the first: no scale to set
        return None, None
    x = vectors[:, 0] / newest  # the newest centre at unit distance
    centres = np.vstack([np.zeros(3), x.reshape(-1, 3)])
    points = {t: -H_pp_inv @ (H_cp.T @ x) for t, (H_cp, H_pp_inv) in eliminated.items()}
    if not _in_front(centres, points, tracks, share=0.5):  # the null vector's sign is free
        centres, points = -centres, {t: -p for t, p in points.items()}
    return centres, points


def _in_front(centres, points, tracks, share=0.9):
    """Whether most points lie in front of the first camera that sees them (the sign)."""
    front = [tracks[t][0][1] @ (p - centres[tracks[t][0][0]]) > 0 for t, p in points.items()]
    return bool(front) and np.mean(front) >= share
