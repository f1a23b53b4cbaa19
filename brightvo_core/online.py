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
OnlineEstimator: the VioPipeline for live sensor streams (what the ROS node wraps).

Callbacks stay thin and never wait for the network: IMU samples go into a queue and images
into a short queue (PENDING_FRAMES); the worker takes the oldest frame, feeds the queued IMU
first, runs the pipeline and hands each StateEstimate to the ``on_state`` callback. When frames
arrive faster than the pipeline, the oldest pending frame is dropped and counted: latency stays
bounded, nothing queues without limit. Bad input is counted by reason, never raised.
"""

import collections
import logging
import threading
import time

from brightvo_core.backend.propagation import ImuPropagator
from brightvo_core.pipeline import VioPipeline

LOG = logging.getLogger(__name__)
_IMU_QUEUE = 20_000  # 50 s at 400 Hz: far more than one forward pass ever needs
_IMU_WAIT_S = 0.05
# two frames may wait: one slow pass (a GC pause, a busy core) costs latency, not a frame;
# a pipeline slower than the camera on average still drops, so latency stays bounded
PENDING_FRAMES = 2


class OnlineEstimator:
    """Thread-safe front door; ``start()`` the worker, ``stop()`` it on shutdown."""

    def __init__(self, config, frontend, on_state):
        self.pipeline = VioPipeline(config, frontend)
        self.on_state = on_state
        self.propagator = ImuPropagator(self.pipeline.smoother.pim_params)
        self.counters = collections.Counter()
        self.latency_ms = collections.deque(maxlen=200)
        self._imu = collections.deque(maxlen=_IMU_QUEUE)
        self._gnss = collections.deque(maxlen=100)
        self._frames = collections.deque()
        self._lock = threading.Condition()
        self._reset_reason = None
        self._running = None  # None: not begun; True: working; False: stopped
        self._keep_going = lambda: True
        self._thread = None
        self._last_image_ns = None

    # --- callbacks (any thread) -------------------------------------------------------------
    def add_imu(self, sample, propagate=True):
        """
        Queue a sample for the estimator; returns the IMU-rate state (None until tracking).

        ``propagate`` false (nobody listens at the IMU rate) skips the propagation, which
        then resumes from the next keyframe.
        """
        with self._lock:
            if len(self._imu) == self._imu.maxlen:
                self.counters['imu dropped (queue full)'] += 1
            self._imu.append(sample)
            self.counters['imu in'] += 1
        if not propagate:
            self.propagator.suspend()
            return None
        return self.propagator.add(sample)

    def add_gnss(self, fix):
        with self._lock:
            self._gnss.append(fix)

    def add_image(self, frame):
        """Offer a frame; with the queue full the oldest waiting one is dropped (counted)."""
        with self._lock:
            if len(self._frames) >= PENDING_FRAMES:
                self._frames.popleft()
                self.counters['frames dropped (busy)'] += 1
            self._frames.append((frame, time.perf_counter()))
            self.counters['frames in'] += 1
            self._lock.notify()

    def count(self, reason):
        """Count a message the caller rejected (bad encoding, NaN, ...)."""
        with self._lock:
            self.counters[reason] += 1

    def reset(self, reason='requested'):
        with self._lock:
            self._reset_reason = reason
            self._lock.notify()

    # --- worker -----------------------------------------------------------------------------
    def start(self):
        """Work on a thread of its own (tests, embedding); stop() ends it."""
        if not self._claim():
            return
        self._thread = threading.Thread(target=self._work, name='brightvo-estimator',
                                        daemon=True)
        self._thread.start()

    def run(self, keep_going=lambda: True):
        """
        Work in the calling thread until stop(), or until ``keep_going()`` turns false.

        The node runs this on its main thread: torch's OpenMP pool, once the main thread has
        used it (loading a model does), runs other threads' forward passes 2-3x slower
        (measured: 32 vs 12 ms for the demo network on 2 cores).
        """
        if self._claim():
            self._keep_going = keep_going
            self._work()

    def _claim(self):
        with self._lock:
            if self._running is not None:  # already working, or stopped before it began
                return False
            self._running = True
            return True

    def stop(self, timeout_s=5.0):
        with self._lock:
            self._running = False
            self._lock.notify()
        if self._thread is not None:
            self._thread.join(timeout_s)

    def _next(self):
        with self._lock:
            while (self._running and not self._frames and self._reset_reason is None
                   and self._keep_going()):
                self._lock.wait(0.1)
            if not self._running or not self._keep_going():
                self._running = False
                return None, [], None
            reason, self._reset_reason = self._reset_reason, None
            item = self._frames.popleft() if self._frames else None
            imu = list(self._imu)
            self._imu.clear()
            return item, imu, reason

    def _work(self):
        while True:
            item, imu, reason = self._next()
            if item is None and reason is None and not self._running:
                return
            if reason is not None:
                self.pipeline.reset(reason)
            for sample in imu:
                self.pipeline.add_imu(sample)
            self._drain_imu()  # and the GNSS fixes queued meanwhile
            if item is not None:
                self._process(*item)

    def _drain_imu(self):
        with self._lock:
            imu = list(self._imu)
            self._imu.clear()
            gnss = list(self._gnss)
            self._gnss.clear()
        for sample in imu:
            self.pipeline.add_imu(sample)
        for fix in gnss:
            self.pipeline.add_gnss(fix)

    def _await_imu(self, frame):
        """
        Give the IMU a moment to cover the frame's stamp.

        The sample just after the stamp usually arrives a few ms after the image; without it
        the keyframe would go without IMU.
        """
        buffer = self.pipeline.imu
        if not self.pipeline.uses_imu or buffer.newest_ns is None:
            return
        deadline = time.perf_counter() + _IMU_WAIT_S
        while buffer.newest_ns < frame.t_ns and time.perf_counter() < deadline and self._running:
            time.sleep(0.002)
            self._drain_imu()
        if buffer.newest_ns < frame.t_ns:
            with self._lock:
                self.counters['frames before their IMU'] += 1

    def _process(self, frame, received_s):
        self._await_imu(frame)
        try:
            state = self.pipeline.add_image(frame)
        except Exception:  # never let one frame kill the estimator thread
            LOG.exception('frame at %d ns failed; resetting', frame.t_ns)
            self.pipeline.reset('unexpected error')
            with self._lock:
                self.counters['frames failed'] += 1
            return
        with self._lock:
            self.latency_ms.append((time.perf_counter() - received_s) * 1e3)
            self.counters['frames processed'] += 1
        if state is not None:
            with self._lock:
                self.counters['estimates out'] += 1
            smoother = self.pipeline.smoother
            self.propagator.restart(smoother.last, smoother.T_odom_body)
            self.on_state(state)

    def wait_idle(self, timeout_s=10.0):
        """Block until no frame is pending (for tests and orderly shutdown)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            with self._lock:
                if not self._frames:
                    return True
            time.sleep(0.005)
        return False

    def diagnostics(self):
        """Return a snapshot for diagnostics: counters, latency, the pipeline's counters."""
        with self._lock:
            counters = dict(self.counters)
            latency = sorted(self.latency_ms)
        status = {**counters, **{f'pipeline {k}': v for k, v in self.pipeline.counters.items()},
                  **{f'imu {k}': v for k, v in self.pipeline.imu.counts.items()}}
        if latency:
            status['latency median ms'] = latency[len(latency) // 2]
            status['latency max ms'] = latency[-1]
        for stage, summary in self.pipeline.timings.summary().items():
            status[f'{stage} median ms'] = round(summary['median_ms'], 2)
        return status
