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

Callbacks stay thin and never wait for the network: every message goes into one queue in
arrival order; the worker takes what has queued, passes it through the SensorSync (the same
ingest path ``brightvo run`` uses: an image waits until the IMU covers it, bounded), feeds the
pipeline and hands each StateEstimate to the ``on_state`` callback. At most PENDING_FRAMES
images queue: when frames arrive faster than the pipeline, the oldest is dropped and counted,
so latency stays bounded and nothing queues without limit. Bad input is counted, never raised.
"""

import collections
import logging
import threading
import time

from brightvo_core.backend.propagation import ImuPropagator
from brightvo_core.pipeline import VioPipeline
from brightvo_core.sync import GNSS, IMAGE, IMU, SensorSync

LOG = logging.getLogger(__name__)
_IMU_QUEUE = 20_000  # 50 s at 400 Hz: far more than one forward pass ever needs
# four frames may wait: a stall of a few hundred ms (a GC pause, a busy core: 340 ms seen with
# the network on 2 cores) costs latency, not frames; a pipeline slower than the camera on
# average still drops, so latency stays bounded
PENDING_FRAMES = 4
_IDLE_WAIT_S = 0.1
_SYNC_WAIT_S = 0.005  # while an image waits for its IMU: how often its wait is checked
# how an image ended (OnlineEstimator's on_frame; vo_node publishes it on ~/frames)
ESTIMATED, NO_ESTIMATE, FAILED, DROPPED = 'estimated', 'no estimate', 'failed', 'dropped (busy)'
FRAME_OUTCOMES = (ESTIMATED, NO_ESTIMATE, FAILED, DROPPED)


class OnlineEstimator:
    """
    Thread-safe front door; ``start()`` the worker (or ``run()`` it here), ``stop()`` it.

    ``now_ns``: the arrival clock that bounds how long an image waits for its IMU
    (monotonic time by default; a replay in tests passes the bag's log time).
    ``on_frame(t_ns, outcome)``: each image's end, estimated or not (FRAME_OUTCOMES), so a
    caller can tell a frame the estimator is still on from one it is done with.
    """

    def __init__(self, config, frontend, on_state, now_ns=time.monotonic_ns, on_frame=None):
        self.pipeline = VioPipeline(config, frontend)
        self.sync = SensorSync(config.imu)
        self.on_state = on_state
        self.on_frame = on_frame or (lambda t_ns, outcome: None)
        self.now_ns = now_ns
        self.propagator = ImuPropagator(self.pipeline.smoother.pim_params)
        self.counters = collections.Counter()
        self.latency_ms = collections.deque(maxlen=200)
        self._queue = collections.deque()  # (kind, value, arrival_ns)
        self._queued = collections.Counter()  # per kind
        self._received_s = {}  # image stamp -> perf_counter at arrival, for latency
        self._lock = threading.Condition()
        self._reset_reason = None
        self._flush = False
        self._busy = False
        self._wake_on_imu = False
        self._running = None  # None: not begun; True: working; False: stopped
        self._keep_going = lambda: True
        self._thread = None

    # --- callbacks (any thread) -------------------------------------------------------------
    def add_imu(self, sample, propagate=True):
        """
        Queue a sample for the estimator; returns the IMU-rate state (None until tracking).

        ``propagate`` false (nobody listens at the IMU rate) skips the propagation, which
        then resumes from the next keyframe.
        """
        with self._lock:
            if self._queued[IMU] >= _IMU_QUEUE:
                self.counters['imu dropped (queue full)'] += 1
            else:
                self._put(IMU, sample)
                self.counters['imu in'] += 1
                if self._wake_on_imu:  # an image waits for this sample
                    self._lock.notify()
        if not propagate:
            self.propagator.suspend()
            return None
        return self.propagator.add(self.sync.camera_clock(sample))

    def add_gnss(self, fix):
        with self._lock:
            self._put(GNSS, fix)

    def add_image(self, frame):
        """Offer a frame; with the queue full the oldest waiting one is dropped (counted)."""
        dropped = None
        with self._lock:
            if self._queued[IMAGE] >= PENDING_FRAMES:
                dropped = self._drop_oldest_image()
            self._put(IMAGE, frame)
            self._received_s[frame.t_ns] = time.perf_counter()
            self.counters['frames in'] += 1
            self._lock.notify()
        if dropped is not None:
            self.on_frame(dropped.t_ns, DROPPED)

    def _put(self, kind, value):
        self._queue.append((kind, value, self.now_ns()))
        self._queued[kind] += 1

    def _drop_oldest_image(self):
        i = next(i for i, item in enumerate(self._queue) if item[0] == IMAGE)
        frame = self._queue[i][1]
        del self._queue[i]
        self._queued[IMAGE] -= 1
        self._received_s.pop(frame.t_ns, None)
        self.counters['frames dropped (busy)'] += 1
        return frame

    def count(self, reason):
        """Count a message the caller rejected (bad encoding, NaN, ...)."""
        with self._lock:
            self.counters[reason] += 1

    def reset(self, reason='requested'):
        with self._lock:
            self._reset_reason = reason
            self._lock.notify()

    def flush(self):
        """End of the stream: images still waiting for IMU go on without it."""
        with self._lock:
            self._flush = True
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
        """Wait for work; returns (queued messages, reset reason, flush), or None to stop."""
        with self._lock:
            self._busy = False
            waiting = self.sync.waiting > 0
            while (self._running and self._keep_going() and not self._queue
                   and self._reset_reason is None and not self._flush):
                self._lock.wait(_SYNC_WAIT_S if waiting else _IDLE_WAIT_S)
                if waiting:
                    break  # time passed: the waiting image may be due
            if not self._running or not self._keep_going():
                self._running = False
                return None
            batch = list(self._queue)
            self._queue.clear()
            self._queued.clear()
            reason, self._reset_reason = self._reset_reason, None
            flush, self._flush = self._flush, False
            self._busy = True
            return batch, reason, flush

    def _work(self):
        while True:
            work = self._next()
            if work is None:
                return
            batch, reason, flush = work
            if reason is not None:
                self.pipeline.reset(reason)
            released = []
            for kind, value, arrival_ns in batch:
                released += self.sync.add(kind, value, arrival_ns)
            released += self.sync.flush() if flush else self.sync.poll(self.now_ns())
            for kind, value in released:
                self._deliver(kind, value)
            with self._lock:
                self._wake_on_imu = self.sync.waiting > 0

    def _deliver(self, kind, value):
        if kind == IMU:
            self.pipeline.add_imu(value)
        elif kind == GNSS:
            self.pipeline.add_gnss(value)
        else:
            self._process(value)

    def _process(self, frame):
        with self._lock:
            received_s = self._received_s.pop(frame.t_ns, time.perf_counter())
        try:
            states = self.pipeline.add_image(frame)
        except Exception:  # never let one frame kill the estimator thread
            LOG.exception('frame at %d ns failed; resetting', frame.t_ns)
            self.pipeline.reset('unexpected error')
            with self._lock:
                self.counters['frames failed'] += 1
            self.on_frame(frame.t_ns, FAILED)
            return
        with self._lock:
            self.latency_ms.append((time.perf_counter() - received_s) * 1e3)
            self.counters['frames processed'] += 1
        if states:
            with self._lock:
                self.counters['estimates out'] += len(states)
            smoother = self.pipeline.smoother
            self.propagator.restart(smoother.last, smoother.T_odom_body)
        for state in states:
            self.on_state(state)
        self.on_frame(frame.t_ns, ESTIMATED if states else NO_ESTIMATE)

    def wait_idle(self, timeout_s=10.0):
        """Block until the worker has taken everything queued (tests, orderly shutdown)."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            with self._lock:
                if not self._queue and not self._busy and not self._flush:
                    return True
                self._lock.notify()  # IMU alone does not wake the worker: this does
            time.sleep(0.0005)
        return False

    def diagnostics(self):
        """Return a snapshot for diagnostics: counters, latency, the pipeline's counters."""
        with self._lock:
            counters = dict(self.counters)
            latency = sorted(self.latency_ms)
        status = dict(counters)
        # the worker changes these meanwhile: dict() copies each in one step (under the GIL)
        for prefix, source in (('pipeline', self.pipeline.counters),
                               ('imu', self.pipeline.imu.counts), ('sync', self.sync.counters),
                               ('frontend', getattr(self.pipeline.frontend, 'counters', {}))):
            status.update({f'{prefix} {k}': v for k, v in dict(source).items()})
        if latency:
            status['latency median ms'] = latency[len(latency) // 2]
            status['latency max ms'] = latency[-1]
        for stage, summary in self.pipeline.timings.summary().items():
            status[f'{stage} median ms'] = round(summary['median_ms'], 2)
        return status
