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
Sliding-window smoothing over keyframes with GTSAM's incremental fixed-lag smoother.

Keys X(k), V(k), B(k): body pose in the odom frame, world velocity, IMU bias at keyframe k;
S(k), with a learned front end and ``backend.network_scale_sigma`` > 0: the error of its
translation's scale (backend.network_scale).
Between consecutive keyframes: a CombinedImuFactor when IMU covers the interval, the front
end's relative pose (mapped from the camera into the body frame) when it has one, and
zero-velocity / no-motion factors while the vehicle stands still. With a front end that keeps
feature tracks, their landmarks (3-D points with projection factors, backend.landmarks)
replace the pairwise relative pose as the visual measurement. States older than the lag are
marginalised, so cost and memory stay flat in sequence length.
"""

from dataclasses import dataclass
import logging
import time

from brightvo_core.backend import network_scale, noise
from brightvo_core.backend.initialisation import start_jacobian
from brightvo_core.backend.network_drift import NetworkDrift
from brightvo_core.backend.odom import OdomChain
from brightvo_core.errors import EstimatorError
from brightvo_core.geometry import (
    covariance_gtsam_to_ros,
    invert_transform,
    pose_covariance_body_to_world,
)
from brightvo_core.imu.preintegration import preintegrate, preintegration_params
from brightvo_core.timing import StageTimings
from brightvo_core.types import EstimatorStatus, StateEstimate
import gtsam
from gtsam.symbol_shorthand import B, S, V, X
import numpy as np

LOG = logging.getLogger(__name__)
_UNKNOWN_VARIANCE = 1e6
_MIN_DIRECTION_LENGTH_M = 0.5
_DIRECTION_FLOOR_M = 0.01
_RECOVERY_INFLATION = 10.0
# the joint prior holds the tilt; the pose prior's own roll and pitch add nothing to it
_FREE_TILT_RAD = 1e3
_DIRECTION_GATE_SIGMAS = 3.0  # a direction-only motion this far from the prediction is left out
_HELD_SCALE_SIGMA = 1e-4  # the network's scale where no landmarks carry: held (_scale_factors)


@dataclass(frozen=True)
class Keyframe:
    """The newest optimised state (what the next keyframe is predicted from)."""

    index: int
    t_ns: int
    nav: gtsam.NavState
    bias: gtsam.imuBias.ConstantBias
    pose_covariance: np.ndarray  # body tangent, [rot, trans]


class SlidingWindowSmoother:
    """Fixed-lag smoother; ``initialise`` once, then ``add_keyframe`` per camera frame."""

    def __init__(self, config, timings=None):
        self.backend = config.backend
        self.imu_config = config.imu
        self.T_body_cam = config.extrinsics.T_body_cam
        self._cam_to_body_adjoint = gtsam.Pose3(self.T_body_cam).AdjointMap()
        self._gnss_lever = np.asarray(config.extrinsics.body_gnss_xyz_m, float)
        self.pim_params = preintegration_params(config.imu, config.extrinsics.T_body_imu)
        self._R_body_imu = np.asarray(config.extrinsics.T_body_imu, float)[:3, :3]
        self._smoother = None
        self._last = None
        # survives resets: odom continues where it was. Bias errors correlate over the lag:
        # a window's bias is mostly its own measurements' (backend.odom)
        self._odom = OdomChain(bias_correlation_s=self.backend.lag_s)
        # the ISAM2 update's own time, apart from the Python around it (the caller's
        # 'smoother' stage): the one figure GTSAM's settings and the window size move; and
        # the two largest parts of that Python: the landmark factors, the read-back
        # (estimate and covariances)
        self.timings = timings if timings is not None else StageTimings()
        self.recoveries = 0
        self.rejected_directions = 0  # direction-only motions that disagreed with the IMU
        self.landmarks = None        # a LandmarkWindow, when the front end keeps tracks
        self._position_scale = None  # published covariance's factor (_published_covariance)
        self._stamps = {}            # keyframe index -> t_ns, for those in the smoother
        self._landmarks_carried = False  # the newest keyframe's landmarks were its measurement
        self._scale = None  # the network's scale error at the newest keyframe, when modelled
        # what a learned front end's correlated errors add to the published position
        # covariance where it carries alone (backend.network_drift); None: off
        self._drift = NetworkDrift(self.backend.network_drift_sigmas,
                                   self.backend.network_drift_time_s,
                                   self.backend.network_drift_vertical) \
            if self.backend.network_drift_sigmas > 0 else None

    def use_landmarks(self, window, scale_measured=False):
        """
        Take visual measurements as landmarks of feature tracks (a LandmarkWindow).

        ``scale_measured``: another sensor model measures each pair's metric motion (the
        hybrid front end's network), so one camera's scale does not rest on the tracks alone.
        """
        self.landmarks = window
        self._position_scale = None
        if not window.stereo and not scale_measured:  # one camera's tracks alone: the scale
            root = np.ones(6)
            root[:3] = np.sqrt(self.backend.mono_position_variance_scale)
            self._position_scale = np.outer(root, root)

    def use_network_scale(self):
        """Estimate a learned front end's scale error S(k) (``backend.network_scale_sigma``)."""
        if self.backend.network_scale_sigma > 0:
            self._scale = 0.0

    @property
    def network_scale(self):
        """
        Return what the learned front end's translations are multiplied by to be true, or None.

        At the newest keyframe; None unless the scale is modelled (``use_network_scale``).
        """
        return None if self._scale is None else 1.0 + self._scale

    @property
    def initialised(self):
        return self._last is not None

    @property
    def landmarks_carry(self):
        """
        Whether the newest keyframe's landmark observations were its visual measurement.

        True when they were enough to leave the pairwise pose out (with IMU, at least
        ``landmarks.min_observations``); False without landmarks or in a dark stretch.
        """
        return self._landmarks_carried

    @property
    def last(self):
        return self._last

    @property
    def T_odom_body(self):
        """Return the continuous odom pose of the newest keyframe (None before the first)."""
        T = self._odom.T_odom_body
        return None if T is None else np.array(T)

    def felt_acceleration(self, mean_accel_imu):
        """
        Return the body's acceleration (m/s^2) that a mean specific force means to the estimate.

        ``mean_accel_imu``: the IMU's mean reading over a segment (IMU frame); less the newest
        keyframe's accelerometer bias and less gravity at its attitude. A steady acceleration
        is as quiet as rest to the IMU's spread test (initialisation.is_still).
        """
        last = self._last
        accel_imu = np.asarray(mean_accel_imu, float) - last.bias.accelerometer()
        at_rest = last.nav.pose().rotation().unrotate(
            np.array([0.0, 0.0, self.imu_config.gravity_m_s2]))
        return float(np.linalg.norm(self._R_body_imu @ accel_imu - at_rest))

    def _new_smoother(self):
        params = gtsam.ISAM2Params()
        params.setFactorization(self.backend.factorization)
        params.setRelinearizeThreshold(self._relinearisation_thresholds())
        params.relinearizeSkip = 1
        # new factors take the slots of removed ones: otherwise every factor ever added keeps
        # a slot, and the update's cost grew with them until a reset (1000 s drive: ISAM2
        # update median 4.9 -> 8.3 ms as the slots grew from 14k to 144k, with ~500 live
        # factors throughout). With the slots reused the smoother stage's p99 over that drive
        # went from 21.3 to 12.9 ms, its median from 9.9 to 6.8 ms
        params.findUnusedFactorSlots = True
        return gtsam.IncrementalFixedLagSmoother(self.backend.lag_s, params)

    def _relinearisation_thresholds(self):
        """One threshold for every variable, or per kind with stereo points (config)."""
        common = self.backend.relinearize_threshold
        if self.landmarks is None or not self.landmarks.stereo:
            return common
        thresholds = gtsam.ISAM2ThresholdMap()
        # every kind of key in the graph needs an entry (GTSAM looks them up unchecked)
        for kind, dim, value in (('x', 6, common), ('v', 3, common), ('b', 6, common),
                                 ('s', 1, common),
                                 ('l', 3, self.backend.stereo_point_relinearize_m)):
            thresholds.insert((kind, np.full(dim, value)))
        return thresholds

    def initialise(self, t_ns, init, status=EstimatorStatus.INITIALISING):
        """Seed the window with priors from an InitialState; returns the first estimate."""
        pose = gtsam.Pose3(gtsam.Rot3(init.R_world_body), np.zeros(3))
        bias = gtsam.imuBias.ConstantBias(np.asarray(init.accel_bias_m_s2, float),
                                          np.asarray(init.gyro_bias_rad_s, float))
        velocity = np.asarray(init.velocity_world_m_s, float)
        if init.covariance is None:
            priors = _priors(0, pose, velocity, bias,
                             noise.prior_pose(self.backend, init.roll_pitch_sigma_rad),
                             noise.prior_velocity(init.velocity_sigma_m_s),
                             noise.prior_bias(init.gyro_bias_sigma_rad_s,
                                              self.backend.prior_accel_bias_sigma_m_s2))
        else:
            priors = _joint_priors(0, pose, velocity, bias, init.covariance, self.backend)
        self._seed(t_ns, 0, pose, velocity, bias, priors)
        self._odom.rebase(pose.matrix())  # a new world frame
        return self.estimate(status)

    def _seed(self, t_ns, index, pose, velocity, bias, priors):
        """Start a new window at one state with its ``priors`` (a graph)."""
        self._smoother = self._new_smoother()
        self._stamps = {}
        if self.landmarks is not None:
            self.landmarks.clear()
        values = _state_values(index, pose, velocity, bias)
        if self._scale is not None:  # what the scale was is kept; how well, not
            priors.add(network_scale.prior_factor(index, self._scale,
                                                  self.backend.network_scale_sigma))
            values.insert(S(index), np.array([self._scale]))
        self._update(priors, values, index, t_ns)
        self._read(index, t_ns)

    def body_motion(self, relative_pose):
        """Front-end camera motion -> (T_bprev_bcur, covariance in the body tangent)."""
        T_bc = self.T_body_cam
        T_body = T_bc @ relative_pose.T_cprev_ccur @ invert_transform(T_bc)
        Ad = self._cam_to_body_adjoint
        return T_body, Ad @ relative_pose.covariance_rot_trans @ Ad.T

    def _direction_agrees(self, relative_pose, T_predicted):
        """
        Whether a direction-only motion points where the IMU's prediction goes (3 sigmas).

        The sigmas are the direction's own and the prediction's (the last keyframe's velocity
        uncertainty over the step). In a turn with few tracks the two-view direction can be
        tens of degrees off at a sigma of one (one camera, day drive of seed 2 at 51-54 s:
        35-136 deg), and held across its direction it pulled the step's length to nothing:
        the speed fell from 8 to 1.3 m/s in half a second and stayed wrong.
        """
        u, lever, direction_var = self._direction_parts(relative_pose, T_predicted[:3, :3])
        step = T_predicted[:3, 3] - lever
        length = float(np.linalg.norm(step))
        if length < 1e-6 or np.linalg.norm(u) < 1e-12:
            return True
        cos = float(u @ step) / (float(np.linalg.norm(u)) * length)
        angle = float(np.arccos(np.clip(cos, -1.0, 1.0)))
        dt_s = (relative_pose.t_cur_ns - relative_pose.t_prev_ns) * 1e-9
        velocity_var = float(np.trace(self._velocity_cov))
        predicted_var = velocity_var * dt_s ** 2 / max(length, _MIN_DIRECTION_LENGTH_M) ** 2
        return angle <= _DIRECTION_GATE_SIGMAS * np.sqrt(direction_var + predicted_var)

    def _direction_parts(self, relative_pose, R_body):
        """
        Return a direction-only motion's pieces in the body frame: (u, lever, variance).

        u: the camera's translation direction (not normalised); lever: (I - R_body) p, what the
        camera's lever arm p adds to the body's translation when it turns by R_body; variance:
        the direction's (rad^2, the mean of its translation block).
        """
        T_bc = self.T_body_cam
        p = T_bc[:3, 3]
        return (T_bc[:3, :3] @ relative_pose.T_cprev_ccur[:3, 3], p - R_body @ p,
                float(np.mean(np.diag(relative_pose.covariance_rot_trans)[3:])))

    def direction_only_motion(self, relative_pose, T_predicted):
        """
        Turn a monocular (direction-only) camera motion into a body motion for the graph.

        The body translation is s u + (I - R) p: u the camera's translation direction in the
        body frame, p the camera's lever arm, s unknown. s is set from the IMU prediction and
        left free (a huge variance along u); across u the variance is the direction's,
        scaled by s. So the camera constrains rotation and direction, the IMU the length.
        """
        T_body, cov_body = self.body_motion(relative_pose)
        R_body = T_body[:3, :3]
        u, lever, direction_var = self._direction_parts(relative_pose, R_body)
        u /= max(np.linalg.norm(u), 1e-12)
        s = max(0.0, float(u @ (T_predicted[:3, 3] - lever)))
        T_body[:3, 3] = s * u + lever
        along = np.outer(u, u)
        # across the direction the error is length x angle; the length is only predicted, so
        # never let a small prediction make that constraint tight
        across_var = (max(s, _MIN_DIRECTION_LENGTH_M) ** 2 * direction_var
                      + _DIRECTION_FLOOR_M ** 2)
        cov_t = across_var * (np.eye(3) - along) + (10.0 + s) ** 2 * along  # length: free
        cov = np.zeros((6, 6))
        cov[:3, :3] = cov_body[:3, :3]
        cov[3:, 3:] = R_body.T @ cov_t @ R_body  # into the tangent at T_body
        return T_body, cov

    def add_keyframe(self, t_ns, imu_segment=None, relative_pose=None, still=False,
                     settled=False, gnss=None, tracks=None, network_pose=None):
        """
        Add keyframe k after the last one and optimise; read it back with ``estimate``.

        ``still``: the vehicle stands still (zero-velocity and no-motion factors); ``settled``:
        it has for a while, so those factors tighten. ``gnss``: (keyframe index, antenna
        position, 3x3 covariance) triples in the smoother's frame, for this keyframe or the
        previous one. ``tracks``: (previous, current) TrackedFrame of the two keyframes, for
        the landmark window (then the relative pose is a factor only without IMU or while few
        landmarks are seen; otherwise it is just the starting guess). ``network_pose``: a
        second, metric relative pose of the same pair from another sensor model (the hybrid
        front end's network), always a factor of its own. At least one of imu_segment,
        relative_pose and network_pose must be given. A failed update re-seeds the window at
        the predicted state with inflated uncertainty; then this returns True.
        """
        last = self._last
        k, dt_s = last.index + 1, (t_ns - last.t_ns) * 1e-9
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        pim = None
        if imu_segment is not None:
            pim = preintegrate(imu_segment, self.pim_params, last.bias)
            graph.add(gtsam.CombinedImuFactor(X(k - 1), V(k - 1), X(k), V(k), B(k - 1), B(k),
                                              pim))
            predicted = pim.predict(last.nav, last.bias)
            pose, velocity = predicted.pose(), predicted.velocity()
        else:
            graph.add(gtsam.BetweenFactorConstantBias(B(k - 1), B(k),
                                                      gtsam.imuBias.ConstantBias(),
                                                      noise.bias_walk(self.imu_config, dt_s)))
        if relative_pose is not None and not relative_pose.metric and pim is None:
            relative_pose = None  # a direction without IMU to scale it cannot place X(k)
        between = self._between(k, relative_pose, None if pim is None else pose)
        second = self._between(k, network_pose, None)
        if second is not None:
            graph.add(second[0])
        if pim is None:
            motions = [m for m in (between, second) if m is not None]
            if not motions:
                raise ValueError('a keyframe needs IMU or a relative pose')
            pose = last.nav.pose().compose(gtsam.Pose3(motions[0][1]))
            velocity = (pose.translation() - last.nav.position()) / max(dt_s, 1e-6)
            graph.add(gtsam.PriorFactorVector(V(k), velocity, noise.unconstrained_velocity()))
        between = None if between is None else between[0]
        start = time.perf_counter()
        seen = self._landmark_measurements(k, t_ns, tracks, pose)
        if seen is not None:
            self.timings.record('landmarks', start)
        # with few landmark observations (the first keyframes, a dark stretch) the pairwise
        # pose is the visual measurement: the same pixels, only one of the two in the graph.
        # Without IMU it stays in as well: a keyframe's projection factors leave before it is
        # marginalised, and nothing else would chain it to the next (the window's pose would
        # float: KITTI 01's smoother estimate was 6.0 m off against 2.2 m for odometry)
        self._landmarks_carried = (seen is not None and pim is not None and len(seen[0])
                                   >= self.landmarks.config.min_observations)
        if between is not None and not self._landmarks_carried:
            graph.add(between)
        if self._scale is not None:
            values.insert(S(k), np.array([self._scale]))
            for factor in self._scale_factors(k, dt_s):
                graph.add(factor)
        if still:
            graph.add(gtsam.PriorFactorVector(V(k), np.zeros(3),
                                              noise.zero_velocity(self.backend, settled)))
            graph.add(gtsam.BetweenFactorPose3(X(k - 1), X(k), gtsam.Pose3(),
                                               noise.no_motion(self.backend, dt_s, settled)))
        for index, position, cov in gnss or ():
            graph.add(gtsam.GPSFactorArm(X(index), np.asarray(position, float),
                                         self._gnss_lever,
                                         noise.gnss_position(cov, self.backend.gnss_min_sigma_m)))
        values.insert(X(k), pose)
        values.insert(V(k), np.asarray(velocity, float))
        values.insert(B(k), last.bias)
        factors, new_points, point_stamps, (remove, folded) = seen or ([], None, {}, ([], []))
        for factor in folded:  # before first_landmark: the window does not track them
            graph.add(factor)
        first_landmark = graph.size()
        for factor in factors:
            graph.add(factor)
        if new_points is not None:
            values.insert(new_points)
        try:
            self._update(graph, values, k, t_ns, remove, point_stamps)
            if seen is not None:
                # the landmark factors' slots, and only theirs (a factor added after them
                # would otherwise be taken for one, and removed with its point)
                self.landmarks.placed(list(self._smoother.getISAM2Result().getNewFactorsIndices())
                                      [first_landmark:first_landmark + len(factors)])
            start = time.perf_counter()
            self._read(k, t_ns)
            self.timings.record('read back', start)
            if seen is not None:
                self.landmarks.refresh(self._smoother.calculateEstimate())
            self._drift_on(last, dt_s, network_pose or relative_pose, still)
        # GTSAM raises ValueError from its variable index when a marginalisation leaves the
        # Bayes tree inconsistent (it did for points marginalised before their keyframes):
        # re-seeding beats losing the node
        except (RuntimeError, ValueError) as err:
            try:
                self._recover(k, t_ns, pose, velocity, err)
            except (RuntimeError, ValueError) as again:
                raise EstimatorError(f'smoother failed and could not re-seed: {again}') from err
            return True
        return False

    def _drift_on(self, last, dt_s, pose, still):
        """Move the network's drift on; it grows where a learned pose carried the keyframe."""
        if self._drift is None:
            return
        if pose is None or not pose.learned or still or self._landmarks_carried:
            self._drift.advance(dt_s)  # something else carried it: the error only decorrelates
            return
        R_world_cam = last.nav.pose().rotation().matrix() @ self.T_body_cam[:3, :3]
        self._drift.advance(dt_s, R_world_cam, pose)

    def _between(self, k, relative_pose, predicted):
        """
        (BetweenFactorPose3 X(k-1) -> X(k), T_body) of a front end's pose, or None.

        A direction-only pose takes its length from ``predicted`` (the IMU's pose of X(k)).
        """
        if relative_pose is None:
            return None
        if relative_pose.metric:
            T_body, cov_body = self.body_motion(relative_pose)
        else:
            T_predicted = invert_transform(self._last.nav.pose().matrix()) @ predicted.matrix()
            if not self._direction_agrees(relative_pose, T_predicted):
                self.rejected_directions += 1
                return None
            T_body, cov_body = self.direction_only_motion(relative_pose, T_predicted)
        pose_noise = noise.pose_from_covariance(cov_body, self.backend.vo_min_sigma)
        if relative_pose.learned and relative_pose.metric and self._scale is not None:
            along = self.T_body_cam[:3, :3] @ relative_pose.T_cprev_ccur[:3, 3]
            return network_scale.scaled_between(X(k - 1), X(k), k, T_body, along,
                                                pose_noise), T_body
        return gtsam.BetweenFactorPose3(X(k - 1), X(k), gtsam.Pose3(T_body), pose_noise), T_body

    def _scale_factors(self, k, dt_s):
        """
        Return S(k)'s factors: the process from S(k-1); with tracks, a hold unless they carry.

        A stereo rig's landmarks measure the same motion as the network, metric, so while
        they carry the window tells the network's scale. Where they do not (midnight), only
        the IMU would, and it mistook its own bias for the scale: six 60 s midnight drives,
        `hybrid`, 5.08 -> 5.32 m mean ATE with the scale free there. One camera's tracks
        take their scale from the network and the IMU, so freed the scale drifted (held-out
        drives, 0.39 -> 1.02 m by day). So it holds what a stereo rig's tracks taught it.
        Without tracks (the network's front end alone) the IMU is all there is to teach it.
        """
        b = self.backend
        factors = [network_scale.process_factor(k, dt_s, b.network_scale_sigma,
                                                b.network_scale_time_s)]
        taught = self.landmarks is not None and self.landmarks.stereo and self._landmarks_carried
        if self.landmarks is not None and not taught:
            factors.append(network_scale.prior_factor(k, self._scale, _HELD_SCALE_SIGMA))
        return factors

    def _landmark_measurements(self, k, t_ns, tracks, pose):
        """
        Return keyframe k's landmark factors, new point values, point stamps and removals.

        Point stamps: {key: ns}; removals: (slots to remove, factors folded into the prior).
        None without tracks. Module docstring of backend.landmarks for which points leave.
        """
        if tracks is None or self.landmarks is None:
            return None
        window = self.landmarks
        span_s = min(self.backend.lag_s, window.config.window_s)
        kept_from_ns = t_ns - span_s * 1e9 + 1e6
        remove = window.leaving(min((i for i, t in self._stamps.items() if t >= kept_from_ns),
                                    default=k), set(self._leaving(t_ns)))
        previous, current = tracks
        factors, values, seen = [], gtsam.Values(), []
        if not window.observed(k - 1) and self._stamps.get(k - 1, 0) >= kept_from_ns:
            f, v, seen = window.observe(k - 1, previous, self._last.nav.pose().matrix())
            factors = f
            values.insert(v)
        f, v, now = window.observe(k, current, pose.matrix())
        values.insert(v)
        stamps = {}
        for key, index in seen + now:  # a point seen in both frames: the newer stamp
            stamps[key] = max(stamps.get(key, 0), self._stamps.get(index, t_ns))
        return factors + f, values, stamps, remove

    def _leaving(self, t_ns):
        """Return the keyframes the next update marginalises, as GTSAM decides it (seconds)."""
        return [i for i, t in self._stamps.items()
                if t * 1e-9 < t_ns * 1e-9 - self.backend.lag_s]

    def _update(self, graph, values, index, t_ns, remove=(), point_stamps=None):
        stamps = gtsam.FixedLagSmootherKeyTimestampMap()
        keys = (X(index), V(index), B(index)) + ((S(index),) if self._scale is not None else ())
        for key in keys:
            stamps.insert((key, t_ns * 1e-9))
        for key, stamp_ns in (point_stamps or {}).items():
            stamps.insert((key, stamp_ns * 1e-9))
        for old in self._leaving(t_ns):
            del self._stamps[old]  # marginalised in this update
        self._stamps[index] = t_ns
        start = time.perf_counter()
        self._smoother.update(graph, values, stamps, list(remove))
        self.timings.record('isam2 update', start)

    def _read(self, index, t_ns):
        sm = self._smoother
        pose = sm.calculateEstimatePose3(X(index))
        previous, joint, self._velocity_cov = self._increment(index, self._last)
        dt_s = 0.0 if self._last is None else (t_ns - self._last.t_ns) * 1e-9
        self._advance_odom(previous, pose, joint, dt_s)
        velocity = sm.calculateEstimateVector(V(index))
        bias = sm.calculateEstimateConstantBias(B(index))
        if self._scale is not None:
            self._scale = float(sm.calculateEstimateVector(S(index))[0])
        # X(k)'s marginal is a block of the joint: one covariance query less a keyframe
        self._last = Keyframe(index, t_ns, gtsam.NavState(pose, velocity), bias,
                              joint[6:12, 6:12].copy())

    def _advance_odom(self, previous, pose, joint, dt_s):
        """
        Move the odom pose by the newest motion X(k-1) -> X(k), as the current solution sees it.

        Without X(k-1) in the window (first state, re-seed) the previous estimate stands in,
        and after a reset odom holds, then follows from where it stood (backend.odom).
        """
        if self._last is None and self._odom.T_odom_body is not None:
            return  # a fresh start: hold the odom pose, then follow from here
        self._odom.advance(previous, pose.matrix(), joint, dt_s)

    def _increment(self, index, last):
        """
        Return X(k-1)'s pose, the joint covariance of X(k-1), X(k), B(k) and V(k)'s (3x3).

        Poses in the body tangent; the joint is 12x12 without B(k) where X(k-1) is not in the
        window. One joint query for all, not a second one for V(k).
        """
        sm, new = self._smoother, X(index)
        if last is not None and last.index == index - 1:
            try:
                keys = (X(index - 1), new, B(index))
                joint = sm.getISAM2().jointMarginalCovariance([*keys, V(index)])
                return (sm.calculateEstimatePose3(keys[0]).matrix(),
                        np.block([[joint.at(a, b) for b in keys] for a in keys]),
                        joint.at(V(index), V(index)))
            except (RuntimeError, IndexError, ValueError):  # not in this window (re-seeded)
                pass
        cov = np.zeros((12, 12))
        cov[6:, 6:] = sm.marginalCovariance(new)
        velocity_cov = sm.marginalCovariance(V(index))
        if last is None:
            return sm.calculateEstimatePose3(new).matrix(), cov, velocity_cov
        cov[:6, :6] = last.pose_covariance
        return last.nav.pose().matrix(), cov, velocity_cov

    def _recover(self, index, t_ns, pose, velocity, err):
        """Re-seed at the predicted state, trusting it less than the last good one."""
        self.recoveries += 1
        first_line = next((line for line in str(err).splitlines() if line.strip()), repr(err))
        LOG.warning('smoother update failed at keyframe %d (%s); re-seeding from the last '
                    'good state', index, first_line.strip())
        cov = self._last.pose_covariance * _RECOVERY_INFLATION
        velocity = np.asarray(velocity, float)
        self._seed(t_ns, index, pose, velocity, self._last.bias, _priors(
            index, pose, velocity, self._last.bias,
            noise.pose_from_covariance(cov, self.backend.vo_min_sigma),
            noise.prior_velocity(self.backend.moving_start_velocity_sigma_m_s),
            noise.prior_bias(self.backend.prior_gyro_bias_sigma_rad_s,
                             self.backend.prior_accel_bias_sigma_m_s2)))

    def estimate(self, status):
        """Return the newest keyframe as a StateEstimate (covariances in ROS order, world axes)."""
        last = self._last
        T = last.nav.pose().matrix()
        R = T[:3, :3]
        pose_cov = self._published_covariance(R, last.pose_covariance)
        twist_cov = np.eye(6) * _UNKNOWN_VARIANCE
        twist_cov[:3, :3] = R.T @ self._velocity_cov @ R  # linear part in the body frame
        return StateEstimate(last.t_ns, T, last.nav.velocity(), pose_cov,
                             last.bias.gyroscope(), last.bias.accelerometer(), status, twist_cov,
                             self.T_odom_body, self._odom.keyframe_covariance(T, pose_cov))

    def predict(self, imu_segment, status):
        """IMU-rate propagation from the newest keyframe (not added to the graph)."""
        last = self._last
        pim = preintegrate(imu_segment, self.pim_params, last.bias)
        nav = pim.predict(last.nav, last.bias)
        # body tangent at the prediction; the first-order growth of the pose's covariance
        cov_rel = pim.preintMeasCov()[:6, :6]
        return self._after_keyframe(imu_segment.t1_ns, nav.pose().matrix(), nav.velocity(),
                                    last.pose_covariance + cov_rel, cov_rel, status)

    def follow(self, t_ns, relative_pose, status):
        """Place a frame after the newest keyframe by the front end's (metric) motion."""
        last = self._last
        T_rel, cov_rel = self.body_motion(relative_pose)
        Ad = gtsam.Pose3(invert_transform(T_rel)).AdjointMap()  # into the new body tangent
        cov = Ad @ last.pose_covariance @ Ad.T + cov_rel
        return self._after_keyframe(t_ns, last.nav.pose().matrix() @ T_rel,
                                    last.nav.velocity(), cov, cov_rel, status)

    def _after_keyframe(self, t_ns, T, velocity, cov_body, cov_rel, status):
        """
        Return the StateEstimate of a pose reached from the newest keyframe (odom with it).

        ``cov_body``: the pose's covariance, ``cov_rel`` the motion's from the keyframe (both
        in the new body tangent).
        """
        last = self._last
        pose_cov = self._published_covariance(T[:3, :3], cov_body)
        T_odom, yaw_var = self._odom.reached(last.nav.pose().matrix(), T, cov_rel)
        return StateEstimate(t_ns, T, velocity, pose_cov, last.bias.gyroscope(),
                             last.bias.accelerometer(), status, T_odom_body=T_odom,
                             odom_covariance_ros=self._odom.covariance(T, pose_cov, T_odom,
                                                                       yaw_var))

    def _published_covariance(self, R_world_body, cov_body):
        """
        Return a pose's covariance as published (ROS order, world axes).

        Where one camera's tracks alone give the scale, the position block is scaled by
        ``mono_position_variance_scale`` (a congruence: the matrix stays positive definite):
        the scale rests on the tracks' flow, whose bias in the dark no factor models
        (BackendConfig says more).
        """
        cov = covariance_gtsam_to_ros(pose_covariance_body_to_world(R_world_body, cov_body))
        if self._position_scale is not None:
            cov = cov * self._position_scale
        if self._drift is not None:
            cov[:3, :3] += self._drift.covariance
        return cov

    def health_problem(self, state):
        """Return a reason to reset when the estimate is implausible, else None."""
        b = self.backend
        speed = float(np.linalg.norm(state.velocity_world_m_s))
        if speed > b.max_speed_m_s:
            return f'speed {speed:.1f} m/s above {b.max_speed_m_s} m/s'
        if np.abs(state.gyro_bias_rad_s).max() > b.max_gyro_bias_rad_s:
            return f'gyro bias {np.abs(state.gyro_bias_rad_s).max():.3f} rad/s out of bounds'
        if np.abs(state.accel_bias_m_s2).max() > b.max_accel_bias_m_s2:
            return f'accelerometer bias {np.abs(state.accel_bias_m_s2).max():.2f} m/s^2 out of ' \
                   'bounds'
        # the smoother's own uncertainty, not the published one: one camera's scaling of the
        # published covariance must not move the point at which the estimate is given up
        variances = np.diag(state.pose_covariance_ros)[:3]
        if self._drift is not None:
            variances = variances - np.diag(self._drift.covariance)
        if self._position_scale is not None:
            variances = variances / np.diag(self._position_scale)[:3]
        sigma = float(np.sqrt(np.max(variances)))
        if not np.isfinite(sigma) or sigma > b.max_position_sigma_m:
            return f'position uncertainty {sigma:.1f} m blew up'
        return None

    def reset(self):
        self._smoother = None
        self._last = None
        self._stamps = {}
        self._landmarks_carried = False
        if self._drift is not None:
            self._drift.reset()
        if self._scale is not None:
            self._scale = 0.0  # a reset may be the scale's doing: start again from none
        if self.landmarks is not None:
            self.landmarks.clear()


def _state_values(index, pose, velocity, bias):
    """Return one state's values."""
    values = gtsam.Values()
    values.insert(X(index), pose)
    values.insert(V(index), velocity)
    values.insert(B(index), bias)
    return values


def _priors(index, pose, velocity, bias, pose_noise, velocity_noise, bias_noise):
    """Return separate priors on a state's pose, velocity and bias (a graph)."""
    graph = gtsam.NonlinearFactorGraph()
    graph.add(gtsam.PriorFactorPose3(X(index), pose, pose_noise))
    graph.add(gtsam.PriorFactorVector(V(index), velocity, velocity_noise))
    graph.add(gtsam.PriorFactorConstantBias(B(index), bias, bias_noise))
    return graph


def _joint_priors(index, pose, velocity, bias, covariance, backend):
    """
    Fix a state's yaw and origin (the new frame's) and hold the rest by one joint Gaussian.

    ``covariance``: of start_jacobian's coordinates, linear in the tangent at the seed.
    """
    graph = gtsam.NonlinearFactorGraph()
    graph.add(gtsam.PriorFactorPose3(X(index), pose, noise.prior_pose(backend, _FREE_TILT_RAD)))
    # whitened by hand: a JacobianFactor takes only diagonal noise
    L = np.linalg.cholesky(np.asarray(covariance, float))
    A = np.linalg.solve(L, start_jacobian(pose.rotation().matrix(), velocity))
    joint = gtsam.JacobianFactor(X(index), A[:, :6], V(index), A[:, 6:9], B(index), A[:, 9:],
                                 np.zeros(len(A)), gtsam.noiseModel.Unit.Create(len(A)))
    graph.add(gtsam.LinearContainerFactor(joint, _state_values(index, pose, velocity, bias)))
    return graph
