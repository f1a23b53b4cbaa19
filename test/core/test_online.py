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

"""OnlineEstimator: threads, dropping, bounded latency, counting, resets."""

import collections
import threading
import time

from brightvo_core.config import BrightVOConfig
from brightvo_core.online import DROPPED, ESTIMATED, FRAME_OUTCOMES, NO_ESTIMATE, OnlineEstimator
from brightvo_core.types import ImuSample
import numpy as np
import pytest
from simulated_drive import make_drive, NoisyTruthFrontend


class SlowFrontend(NoisyTruthFrontend):
    """A front end that takes as long as a network forward pass."""

    def __init__(self, *args, delay_s=0.05, **kwargs):
        super().__init__(*args, **kwargs)
        self.delay_s = delay_s

    def estimate(self, previous, current):
        time.sleep(self.delay_s)
        return super().estimate(previous, current)


def collect():
    states, lock = [], threading.Lock()

    def on_state(state):
        with lock:
            states.append(state)
    return states, on_state


def replay_in_lockstep(seconds):
    """Run a simulated drive through an OnlineEstimator, one frame at a time."""
    config = BrightVOConfig()
    drive = make_drive(config, seconds, seed=3)
    states, on_state = collect()
    online = OnlineEstimator(config, NoisyTruthFrontend(drive.truth, config.extrinsics.T_body_cam),
                             on_state)
    online.start()
    for item in drive.events():
        if isinstance(item, ImuSample):
            online.add_imu(item)
        else:
            online.add_image(item)
            online.wait_idle()
    online.flush()  # the last image waits for IMU that never comes
    online.wait_idle()
    return online, drive, states


def test_streams_in_real_order_produce_estimates_for_every_frame():
    online, drive, states = replay_in_lockstep(6.0)
    online.stop()
    assert [s.t_ns for s in states] == list(drive.frame_t_ns)  # the first frame's too
    assert [s.t_ns for s in states] == sorted(s.t_ns for s in states)
    diagnostics = online.diagnostics()
    assert diagnostics.get('frames dropped (busy)', 0) == 0
    assert diagnostics['estimates out'] == len(states)
    assert 'latency median ms' in diagnostics


def test_a_slow_front_end_drops_frames_instead_of_queueing_and_imu_never_waits():
    config = BrightVOConfig()
    drive = make_drive(config, 6.0, seed=3)
    states, on_state = collect()
    frontend = SlowFrontend(drive.truth, config.extrinsics.T_body_cam, delay_s=0.15)
    ends = []  # every image's end, as the node announces it on ~/frames
    online = OnlineEstimator(config, frontend, on_state,
                             on_frame=lambda t_ns, outcome: ends.append((t_ns, outcome)))
    online.start()
    imu_call_ms = []
    for item in drive.events():  # images every 25 ms while the front end takes 150 ms
        if isinstance(item, ImuSample):
            t0 = time.perf_counter()
            online.add_imu(item)
            imu_call_ms.append((time.perf_counter() - t0) * 1e3)
        else:
            online.add_image(item)
            time.sleep(0.025)
    online.flush()
    online.wait_idle()
    online.stop()
    counters = online.diagnostics()
    assert counters['frames dropped (busy)'] > 10
    handled = counters['frames processed'] + counters['frames dropped (busy)']
    assert handled == counters['frames in']
    assert sorted(t for t, _ in ends) == list(drive.frame_t_ns)  # each image ends once
    outcomes = collections.Counter(outcome for _, outcome in ends)
    assert outcomes[DROPPED] == counters['frames dropped (busy)']
    assert outcomes[ESTIMATED] + outcomes[NO_ESTIMATE] == counters['frames processed']
    assert outcomes[ESTIMATED] > 5, outcomes
    assert set(outcomes) <= set(FRAME_OUTCOMES)
    # IMU callbacks never wait for the 150 ms front end (they integrate one sample: ~0.1 ms,
    # more on a loaded machine)
    assert np.percentile(imu_call_ms, 99) < 50.0
    # bounded: at most four frames wait (5 x 150 ms), plus slack for a loaded machine; a
    # queue that grew would reach seconds within this 6 s drive
    assert max(online.latency_ms) < 1500.0
    assert len(states) > 5


def test_reset_is_done_by_the_worker_and_counted():
    online, _, _ = replay_in_lockstep(4.0)
    online.reset('operator request')
    time.sleep(0.2)
    online.stop()
    assert online.pipeline.counters['reset: operator request'] == 1
    assert not online.pipeline.smoother.initialised


def test_imu_rate_states_follow_the_truth_between_keyframes():
    config = BrightVOConfig()
    drive = make_drive(config, 8.0, seed=3)
    _, on_state = collect()
    online = OnlineEstimator(config, NoisyTruthFrontend(drive.truth, config.extrinsics.T_body_cam),
                             on_state)
    online.start()
    propagated = []
    for item in drive.events():
        if isinstance(item, ImuSample):
            state = online.add_imu(item)
            if state is not None:
                propagated.append(state)
        else:
            online.add_image(item)
            online.wait_idle()
    online.stop()
    assert len(propagated) > 800  # 200 Hz once tracking
    stamps = [s.t_ns for s in propagated]
    assert stamps == sorted(stamps)
    # each propagated pose moves with the truth from its keyframe (within a few cm per 0.1 s)
    speed = [np.linalg.norm(s.velocity_world_m_s) for s in propagated[-200:]]
    truth = np.linalg.norm(drive.motion.sample(np.array(stamps[-200:]) / 1e9).velocity_world_m_s,
                           axis=1)
    np.testing.assert_allclose(speed, truth, atol=0.2)


@pytest.mark.parametrize('name', ['geometric', 'tracks'])
def test_a_bag_fed_live_gives_the_trajectory_of_brightvo_run(name):
    """One ingest path: the sample bag message by message through the OnlineEstimator."""
    from pathlib import Path

    from brightvo_core import runner
    from brightvo_core.config import load_config
    from brightvo_core.datasets.rosbag import BagReader
    from brightvo_core.frontends.stereo import StereoPairing
    from brightvo_core.types import ImageFrame

    root = Path(__file__).resolve().parents[2]
    bag = root / 'bags' / 'sim_day.mcap'
    config = runner.bag_extrinsics(bag, load_config(root / 'config' / 'sim.yaml'))
    offline = runner.run_pass(bag, config, runner.make_frontend(name, bag, config)).states
    frontend = runner.make_frontend(name, bag, config)

    clock = [0]
    states, on_state = collect()
    online = OnlineEstimator(config, frontend, on_state, now_ns=lambda: clock[0])
    online.start()
    topics = config.topics
    pairs = StereoPairing(True)
    with BagReader(bag) as reader:
        wanted = [topics.image + '/compressed', topics.right_image + '/compressed', topics.imu]
        for message in reader.messages(wanted):
            clock[0] = message.log_t_ns  # arrival = the bag's log time, as brightvo run has it
            if isinstance(message.value, ImageFrame):
                for frame in pairs.add(message.value, 'right' in message.topic):
                    online.add_image(frame)
            else:
                online.add_imu(message.value, propagate=False)
            online.wait_idle()
    online.flush()
    online.wait_idle()
    online.stop()
    assert len(states) == len(offline) >= 190
    assert [s.t_ns for s in states] == [s.t_ns for s in offline]
    for live, bag_state in zip(states, offline, strict=True):
        np.testing.assert_allclose(live.T_odom_body, bag_state.T_odom_body, atol=1e-9)
