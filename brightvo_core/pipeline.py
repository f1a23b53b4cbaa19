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
VioPipeline: the one object callers talk to (the node, ``brightvo run``, tests, benchmarks).

Values flow one way: add_imu buffers samples; add_image runs the front end on the pair
(last keyframe, current), takes the IMU between the two stamps and gives both to the
smoother, returning a StateEstimate. With a front end whose tracks say the views have not
moved apart enough, the frame is not a keyframe: it is estimated from the last keyframe
without changing the window. Resets (time going backwards, lost tracking, implausible states)
are logged with their reason and counted; nothing here raises on bad sensor data.
"""

import collections
import logging
import time

from brightvo_core.backend.gnss import GnssAligner
from brightvo_core.backend.inertial_alignment import AlignmentFrame, InertialAligner
from brightvo_core.backend.initialisation import initial_state, InitialState, is_still
from brightvo_core.backend.smoother import SlidingWindowSmoother
from brightvo_core.errors import EstimatorError
from brightvo_core.imu.buffer import ImuBuffer
from brightvo_core.timing import StageTimings
from brightvo_core.types import EstimatorStatus
import numpy as np

LOG = logging.getLogger(__name__)
_STILL_CHI2_3DOF = 11.34  # 99 % quantile: a translation this unlikely under zero motion is real
# tracks that moved this far between two frames (0.3 px at the simulator's 230 px focal
# length) moved: standing frames move 0.03 px (median) by day and 0.15-0.2 px at night, the
# car pulling away at 1.1 m/s 0.37 px by day and 0.55 px at night
_MOVING_PARALLAX_RAD = 0.0013
_ALIGN_IMU_WAIT_S = 1.0


def _translation_test(relative):
    """Return (length in m, chi-square under zero motion) of a front end's translation."""
    t = relative.T_cprev_ccur[:3, 3]
    return float(np.linalg.norm(t)), float(t @ np.linalg.solve(
        relative.covariance_rot_trans[3:, 3:], t))


class VioPipeline:
    """Front end + IMU + smoother; see the module docstring for the flow."""

    def __init__(self, config, frontend=None):
        self.config = config.validate()
        self.mode = config.backend.mode
        if self.mode in ('fused', 'vo') and frontend is None:
            raise EstimatorError(f'backend.mode {self.mode!r} needs a front end')
        if self.mode == 'vo' and not getattr(frontend, 'metric', True):
            raise EstimatorError(f'the {frontend.name} front end measures translation '
                                 'direction only; without IMU nothing gives the scale '
                                 '(use backend.mode fused)')
        self.frontend = frontend if self.mode != 'imu' else None
        self._metric_frontend = getattr(self.frontend, 'metric', True)
        self.imu = ImuBuffer(config.imu)
        self.timings = StageTimings()
        self.smoother = SlidingWindowSmoother(config, self.timings)
        # a front end that keeps feature tracks: they become landmarks in the window
        self._tracks = getattr(self.frontend, 'tracks', None)
        self._keyframe_cue = getattr(self.frontend, 'keyframe_cue', None)
        # a hybrid front end: the network's pose of the same pair, a factor of its own
        self._network_pose = getattr(self.frontend, 'network_pose', None)
        # a front end that tracks from frame to frame can start from the gyro's turn
        self._expect_rotation = getattr(self.frontend, 'expect_rotation', None)
        e = config.extrinsics
        self._R_imu_cam = (np.linalg.inv(e.T_body_imu) @ e.T_body_cam)[:3, :3]
        if getattr(self.frontend, 'learned', False):
            self.smoother.use_network_scale()
        if self._tracks is not None:
            self.smoother.use_landmarks(
                self.frontend.landmark_window(config.extrinsics.T_body_cam),
                scale_measured=self._network_pose is not None)
        # keyframes with tracks: in a turn every frame passes the parallax test, and the IMU
        # bridges the frames between; without IMU the keyframes are all that chains the window.
        # Only while landmarks carry the window: where few are seen (midnight), each keyframe's
        # pairwise (or network) pose is the visual measurement, and fewer keyframes lose it
        self._min_keyframe_gap_ns = (config.backend.keyframe_min_interval_s * 1e9
                                     if self.uses_imu else 0)
        # one camera + IMU: a moving start is solved from the first tracks (scale, gravity)
        self._aligner = None
        if self._tracks is not None and self.uses_imu and not self._metric_frontend:
            self._aligner = InertialAligner(config.backend, self.smoother.pim_params,
                                            self.smoother.landmarks,
                                            config.extrinsics.T_body_imu)
        self.counters = collections.Counter()
        self._previous = None
        self._keyframe = None  # the frame of the newest keyframe
        self._init_ns = None
        self._last_vo_ns = None
        self._still_since_ns = None
        self._accel_at_rest = None
        self._moving_before_start = False
        self._realigning = False  # a rough start stands in until the alignment solves
        self.gnss = GnssAligner(config.backend, config.extrinsics.body_gnss_xyz_m)

    @property
    def uses_imu(self):
        return self.mode in ('fused', 'imu')

    def add_imu(self, sample):
        """Buffer one ImuSample (dropped and counted when implausible or too late)."""
        if self.uses_imu:
            self.imu.add(sample)

    def add_gnss(self, fix):
        """Take one GnssFix; it constrains the keyframe nearest in time once aligned."""
        self.gnss.add(fix)

    def reset(self, reason='requested'):
        """Start over from the next frame; the reason is logged and counted."""
        LOG.warning('pipeline reset: %s', reason)
        self.counters[f'reset: {reason.split(" (")[0]}'] += 1
        self.counters['resets'] += 1
        self.smoother.reset()
        self.gnss.reset()
        if self._aligner is not None:
            self._aligner.clear()
        self._realigning = False
        self._init_ns = None
        self._last_vo_ns = None
        self._moving_before_start = False

    def add_image(self, frame):
        """
        Process one camera frame; returns the StateEstimates it produced, oldest first.

        Mostly this frame's, or none while no estimate exists; the pair that starts the
        estimate gives the previous frame's too (where the estimate begins: KITTI's devkit
        wants one pose per image, the first one included).
        """
        start = time.perf_counter()
        states = self._add_image(frame)
        self.timings.record('frame', start)  # everything a frame costs, front end included
        return states

    def _add_image(self, frame):
        previous = self._previous
        if previous is not None and frame.t_ns <= previous.t_ns:
            self.reset(f'time went backwards ({previous.t_ns} -> {frame.t_ns} ns)')
            self.imu.clear()
            previous = None
        self._previous = frame
        self.counters['frames'] += 1
        if previous is None:
            return []
        if not self.smoother.initialised:
            self._keyframe = None
        anchor = self._keyframe or previous
        relative = self._front_end(anchor, previous, frame)
        if self._keyframe is None:
            states = self._initialise(previous, frame, relative)
        elif self._realigning and (state := self._late_alignment(previous, frame)):
            states = [state]
        else:
            state = (None if self._is_keyframe(anchor, frame, relative)
                     else self._between_keyframes(anchor, frame, relative))
            if state is not None:
                return [state]
            state = self._track(anchor, frame, relative)
            states = [] if state is None else [state]
        self._keyframe = frame if self.smoother.initialised else None
        return states

    def _is_keyframe(self, anchor, frame, relative):
        """
        Whether the frame goes into the window (see backend.keyframe_* in the config).

        Only a front end that keeps tracks gives a cue; with the others every frame is a
        keyframe, as their measurements are frame pairs.
        """
        cue = self._keyframe_cue() if self._keyframe_cue else None
        b = self.config.backend
        if cue is None or relative is None or (
                frame.t_ns - anchor.t_ns >= b.keyframe_max_interval_s * 1e9):
            return True
        inside = frame.t_ns - anchor.t_ns < self._min_keyframe_gap_ns
        if inside and self.smoother.landmarks_carry and not self._no_imu_at_all():
            return False
        parallax_rad, tracked = cue
        keyframe = parallax_rad >= b.keyframe_parallax_rad or tracked < b.keyframe_min_tracked
        if keyframe and inside:
            self.counters['keyframes inside the interval (few landmarks)'] += 1
        return keyframe

    def _between_keyframes(self, anchor, frame, relative):
        """
        Estimate a frame between keyframes without touching the window, or return None.

        From the last keyframe by the IMU's prediction; without IMU, by the front end's
        motion from the keyframe. A direction without IMU places nothing: then the frame is
        a keyframe after all.
        """
        segment = self._imu_segment(anchor.t_ns, frame.t_ns, False)
        if segment is None and not relative.metric:
            return None
        self.counters['frames between keyframes'] += 1
        status = self._status(frame, segment, relative, False)
        if segment is not None:
            return self.smoother.predict(segment, status)
        return self.smoother.follow(frame.t_ns, relative, status)

    def _front_end(self, anchor, previous, frame):
        """Return the front end's motion from ``anchor`` (the last keyframe) to ``frame``."""
        if self.frontend is None:
            return None
        start = time.perf_counter()
        self._hint_rotation(previous, frame)
        relative = self.frontend.estimate(anchor, frame)
        self.timings.record('frontend', start)
        if relative is None:
            self.counters['frames without visual motion'] += 1
        else:
            self._last_vo_ns = frame.t_ns
        return relative

    def _hint_rotation(self, previous, frame):
        """Tell a front end that tracks how the gyro turned the camera since ``previous``."""
        if self._expect_rotation is None:
            return
        segment = self._imu_segment(previous.t_ns, frame.t_ns, False)
        if segment is not None:
            R_cam = self._R_imu_cam.T @ segment.rotation() @ self._R_imu_cam
            self._expect_rotation(previous.t_ns, frame.t_ns, R_cam)

    def _imu_segment(self, t0_ns, t1_ns, count=True):
        if not self.uses_imu:
            return None
        segment = self.imu.between(t0_ns, t1_ns)
        if segment is None or segment.max_gap_ns > self.config.imu.max_gap_s * 1e9:
            if count:
                self.counters['keyframes without IMU'] += 1
            return None
        return segment

    def _initialise(self, previous, frame, relative):
        """Seed at the previous frame, then track the current one (or align, then seed)."""
        b = self.config.backend
        window_ns = int(b.init_window_s * 1e9)
        samples = self.imu.window(previous.t_ns - window_ns, previous.t_ns)
        vo_velocity = None
        metric = self._metric_motion(relative)
        if metric is not None:
            T_body, _ = self.smoother.body_motion(metric)
            vo_velocity = T_body[:3, 3] / ((frame.t_ns - previous.t_ns) * 1e-9)
        # a pair seen moving while the IMU had not spoken yet still counts: a car pulling away
        # at 1 m/s moves tracks about the threshold, so the next pair may fall just under it
        moving = self._moving_before_start = (self._camera_moving(relative)
                                              or self._moving_before_start)
        if self._aligning(samples, moving):
            states = self._aligned_start(previous, frame)  # the tracks, not the pair's pose
            if states is not None:
                return states
        if self.mode == 'fused' and relative is None:
            return []  # the first state needs the camera's motion as well as the IMU
        if self.uses_imu and len(samples) >= 2:
            init = initial_state(samples, self.config.extrinsics.T_body_imu, b, vo_velocity,
                                 moving)
        elif self.mode == 'vo' or (self._no_imu_at_all() and relative.metric):
            init = self._vo_only_start(vo_velocity)  # no IMU: VO chaining, IMU may join later
        else:
            return []  # waiting for IMU before the first state
        first = self._seed(previous, init, 'still' if init.still else 'moving')
        state = self._track(previous, frame, relative)
        return [first] if state is None else [first, state]

    def _metric_motion(self, relative):
        """Return the pair's motion with its length: the front end's, else the network's."""
        if relative is not None and relative.metric:
            return relative
        return self._network()

    def _network(self):
        """Return the hybrid front end's network pose of the pair (its own factor), or None."""
        return self._network_pose() if self._network_pose else None

    def _aligning(self, samples, moving):
        """Whether this start goes through the visual-inertial alignment (one camera, moving)."""
        b = self.config.backend
        return (self._aligner is not None and len(samples) >= 2 and b.vi_align_max_wait_s > 0
                and bool(self._aligner.frames or moving or not is_still(samples, b)))

    def _aligned_start(self, previous, frame):
        """Return the first states by the alignment: [] while it waits, None if it gave up."""
        aligned = self._align(previous, frame)
        if aligned is not None:  # (the fused mode may not have begun a rough start yet)
            return [self._aligned_seed(frame, aligned, 'aligned')]
        if self._aligner.waited_s < self.config.backend.vi_align_max_wait_s:
            return []
        if not self._realigning:  # once: the fused mode may wait for a pair to start from
            LOG.warning('no visual-inertial alignment after %.1f s (the scale needs '
                        'acceleration); starting with the speed unknown until it solves',
                        self._aligner.waited_s)
            self.counters['alignments given up'] += 1
            self._aligner.retry_slowly(after_s=self.config.backend.vi_align_max_wait_s)
        self._realigning = True  # the buffer stays: the window slides on
        return None

    def _late_alignment(self, previous, frame):
        """
        Go on aligning after a rough start; the aligned start replaces it, or None.

        The rough start knows no speed (+- half the top speed), and one camera drifts off
        from it: on the 60 s night drive of seed 3 cut 5 s in, the speed reached 83 m/s and
        the tilt error 60 deg before a reset started the alignment again.
        """
        aligned = self._align(previous, frame)
        if aligned is None:
            return None
        self.counters['rough starts replaced'] += 1
        return self._aligned_seed(frame, aligned, 'aligned, in place of the rough')

    def _aligned_seed(self, frame, init, kind):
        """Seed from the alignment's InitialState: the aligner is done, and any rough start."""
        self._aligner.clear()
        self._realigning = False
        return self._seed(frame, init, kind)

    def _seed(self, frame, init, kind):
        """Start the smoother at a frame from an InitialState; returns the first estimate."""
        first = self.smoother.initialise(frame.t_ns, init)
        self._init_ns = frame.t_ns
        self._moving_before_start = False
        self.counters['initialisations'] += 1
        LOG.info('initialised at %d ns (%s start)', frame.t_ns, kind)
        return first

    def _align(self, previous, frame):
        """
        Buffer the frame pair for the visual-inertial alignment; its InitialState or None.

        Each buffered frame joins the one before it by IMU. A frame the IMU does not cover
        yet (it came late: the node's sync went on without it) is left out and the next one
        joins from the last buffered; IMU missing for longer than _ALIGN_IMU_WAIT_S starts
        the buffer again.
        """
        aligner = self._aligner
        t0_ns = aligner.frames[-1].t_ns if aligner.frames else previous.t_ns
        segment = self._imu_segment(t0_ns, frame.t_ns, False)
        if segment is None:
            if frame.t_ns - t0_ns > _ALIGN_IMU_WAIT_S * 1e9:
                aligner.clear()
            return None
        tracked_previous, tracked = self._tracks()
        if not aligner.frames:
            aligner.add(AlignmentFrame(previous.t_ns, tracked_previous))
        aligner.add(AlignmentFrame(frame.t_ns, tracked, segment))
        start, tries = time.perf_counter(), aligner.tries
        init = aligner.solve()
        if aligner.tries > tries:  # most frames only wait for the next try
            self.timings.record('alignment', start)
        self.counters['frames aligning' if init is None else 'alignments'] += 1
        return init

    def _camera_moving(self, relative):
        """
        Whether the first frame pair shows motion that the IMU alone could miss (a cruise).

        A metric translation well beyond its noise, or, with one camera, tracks that moved
        apart by more than a fraction of a pixel; without either, the IMU decides. (One
        camera's pair pose is no judge: below its static flow it claims zero translation.)
        """
        if relative is not None and relative.metric and self._metric_frontend:
            length, chi2 = _translation_test(relative)
            return bool(length > self.config.backend.still_vo_translation_m
                        and chi2 > _STILL_CHI2_3DOF)
        cue = self._keyframe_cue() if self._keyframe_cue else None
        return cue is not None and cue[0] > _MOVING_PARALLAX_RAD

    def _no_imu_at_all(self):
        """
        Fused mode, but not one IMU sample by the first frame pair: a camera-only stream.

        An IMU runs faster than the camera, so one that exists has spoken by now; waiting
        would only lose the first poses (KITTI odometry needs one per image). An IMU that
        starts later still joins the running estimate.
        """
        return self.mode == 'fused' and self.imu.counts['received'] == 0

    def _vo_only_start(self, vo_velocity):
        b = self.config.backend
        return InitialState(np.eye(3), np.zeros(3) if vo_velocity is None else vo_velocity,
                            np.zeros(3), np.zeros(3), False, b.prior_yaw_sigma_rad,
                            b.moving_start_velocity_sigma_m_s, b.prior_gyro_bias_sigma_rad_s)

    def _track(self, previous, frame, relative):
        segment = self._imu_segment(previous.t_ns, frame.t_ns)
        network = self._network()
        if relative is not None and not relative.metric and segment is None:
            # a direction needs the IMU for its length: a VO gap, unless the network measured
            relative, network = network, None
        if segment is None and relative is None:
            if self._last_vo_ns is None or (
                    frame.t_ns - self._last_vo_ns > self.config.backend.max_imu_only_s * 1e9):
                self.reset('neither IMU nor visual motion')
            return None
        if (self.mode == 'fused' and relative is None and frame.t_ns - self._last_vo_ns
                > self.config.backend.max_imu_only_s * 1e9):
            self.reset(f'no visual motion for over {self.config.backend.max_imu_only_s} s')
            return None
        still = self._still(segment, relative)
        self._still_since_ns = (self._still_since_ns or previous.t_ns) if still else None
        settled = still and (frame.t_ns - self._still_since_ns
                             >= self.config.backend.still_settle_s * 1e9)
        last = self.smoother.last
        gnss = self.gnss.measurements(last.index + 1, frame.t_ns, last)
        start = time.perf_counter()
        try:
            recovered = self.smoother.add_keyframe(
                frame.t_ns, segment, relative, still, settled, gnss,
                self._tracks() if self._tracks else None, network)
        except EstimatorError as err:
            self.reset(str(err).splitlines()[0])
            return None
        self.timings.record('smoother', start)
        if self.smoother.rejected_directions:  # the smoother's, kept across resets
            self.counters['two-view directions rejected'] = self.smoother.rejected_directions
        self.imu.discard_before(frame.t_ns)
        state = self.smoother.estimate(self._status(frame, segment, relative, recovered))
        problem = self.smoother.health_problem(state)
        if problem:
            self.reset(problem)
            return None
        self.gnss.observe(state)
        return state

    def _still(self, segment, relative):
        """
        Standing still: IMU quiet and the front end's translation zero within its noise.

        The IMU alone cannot tell standing from cruising on a smooth road; the camera can.
        """
        if segment is None or relative is None:
            self._accel_at_rest = None
            return False
        cov_t = relative.covariance_rot_trans[3:, 3:]
        length, chi2 = _translation_test(relative)
        mean_accel = np.mean([s.accel_m_s2 for s in segment.samples], axis=0)
        b = self.config.backend
        still = (length <= b.still_vo_translation_m
                 # a front end that did not observe the translation cannot vouch for rest
                 and np.sqrt(np.trace(cov_t) / 3) <= b.still_vo_max_sigma_m
                 and chi2 <= _STILL_CHI2_3DOF
                 and is_still(segment.samples, self.config.backend)
                 and not self._pulling_away(mean_accel)
                 # the network at midnight once saw no motion in a car pulling away at 2 m/s
                 # (2.8 m/s^2): held still, the window jumped 46 m and tilted by 3.6 deg
                 and self.smoother.felt_acceleration(mean_accel) <= b.still_max_accel_m_s2)
        if not still:
            self._accel_at_rest = None
            return False
        if self._accel_at_rest is None:
            self._accel_at_rest = mean_accel
        self.counters['still keyframes'] += 1
        return True

    def _pulling_away(self, mean_accel):
        """Tell a gentle start, quiet on the IMU, by its shift of the mean specific force."""
        rest = self._accel_at_rest
        return rest is not None and (np.linalg.norm(mean_accel - rest)
                                     > self.config.backend.still_accel_change_m_s2)

    def _status(self, frame, segment, relative, recovered):
        if recovered:
            return EstimatorStatus.DEGRADED
        if frame.t_ns - self._init_ns < self.config.backend.init_window_s * 1e9:
            return EstimatorStatus.INITIALISING
        if segment is None:
            return EstimatorStatus.VO_ONLY
        if relative is None:
            return EstimatorStatus.IMU_ONLY
        return EstimatorStatus.TRACKING

    def propagate(self):
        """IMU-rate state at the newest IMU sample, or None before initialisation."""
        last = self.smoother.last
        if last is None or self.imu.newest_ns is None or self.imu.newest_ns <= last.t_ns:
            return None
        segment = self.imu.between(last.t_ns, self.imu.newest_ns)
        return None if segment is None else self.smoother.predict(segment,
                                                                  EstimatorStatus.TRACKING)
