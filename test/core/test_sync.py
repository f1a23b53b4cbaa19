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

"""SensorSync: images wait (bounded) for the IMU to cover them; clocks, order, restarts."""

import dataclasses

from brightvo_core.config import ImuConfig
from brightvo_core.sync import IMAGE, IMU, SensorSync
from brightvo_core.types import ImageFrame, ImuSample
import numpy as np
import pytest

MS = 1_000_000


def imu(t_ms):
    return ImuSample(int(t_ms * MS), [0.0, 0.0, 0.0], [0.0, 0.0, 9.81])


def image(t_ms):
    return ImageFrame(int(t_ms * MS), np.zeros((4, 4), np.uint8))


def stamps(released):
    return [(kind, value.t_ns // MS) for kind, value in released]


@pytest.fixture
def sync():
    return SensorSync(ImuConfig(max_wait_s=0.05), imu_expected=True)


def test_an_image_waits_until_the_imu_covers_its_stamp(sync):
    assert stamps(sync.add(IMU, imu(95), 95 * MS)) == [(IMU, 95)]
    assert sync.add(IMAGE, image(100), 100 * MS) == []  # the IMU is not there yet
    assert stamps(sync.add(IMU, imu(100), 101 * MS)) == [(IMU, 100), (IMAGE, 100)]
    assert sync.waiting == 0 and not sync.counters


def test_the_wait_is_bounded_and_counted(sync):
    sync.add(IMU, imu(90), 90 * MS)
    assert sync.add(IMAGE, image(100), 100 * MS) == []
    assert sync.poll(149 * MS) == []
    assert stamps(sync.poll(150 * MS)) == [(IMAGE, 100)]
    assert sync.counters['images without IMU (waited too long)'] == 1
    # the late IMU still goes on (the pipeline's buffer may use it for the next interval)
    assert stamps(sync.add(IMU, imu(105), 160 * MS)) == [(IMU, 105)]


def test_without_an_imu_images_go_at_once():
    sync = SensorSync(ImuConfig(), imu_expected=False)
    assert stamps(sync.add(IMAGE, image(100), 100 * MS)) == [(IMAGE, 100)]
    live = SensorSync(ImuConfig(), imu_expected=None)  # unknown: wait once an IMU spoke
    assert stamps(live.add(IMAGE, image(100), 100 * MS)) == [(IMAGE, 100)]
    live.add(IMU, imu(150), 150 * MS)
    assert live.add(IMAGE, image(200), 200 * MS) == []


def test_imu_time_offset_moves_imu_stamps_onto_the_camera_clock():
    sync = SensorSync(ImuConfig(time_offset_s=0.02), imu_expected=True)  # IMU stamps 20 ms late
    sync.add(IMAGE, image(100), 100 * MS)
    assert stamps(sync.add(IMU, imu(115), 101 * MS)) == [(IMU, 95)]  # 95 on the camera clock
    assert stamps(sync.add(IMU, imu(121), 102 * MS)) == [(IMU, 101), (IMAGE, 100)]


def test_images_out_of_order_are_sorted_or_dropped_and_a_restart_flushes(sync):
    sync.add(IMAGE, image(200), 200 * MS)
    sync.add(IMAGE, image(100), 201 * MS)  # reordered while both wait: sorted
    assert stamps(sync.add(IMU, imu(250), 202 * MS)) == [(IMU, 250), (IMAGE, 100),
                                                         (IMAGE, 200)]
    assert sync.add(IMAGE, image(150), 203 * MS) == []  # older than one already released
    assert sync.counters['images out of order (dropped)'] == 1
    sync.add(IMU, imu(2990), 2990 * MS)
    sync.add(IMAGE, image(3000), 3000 * MS)
    # the bag starts over: what waited is released before the restart's first image waits
    assert stamps(sync.add(IMAGE, image(10), 3010 * MS)) == [(IMAGE, 3000)]
    assert stamps(sync.add(IMU, imu(20), 3011 * MS)) == [(IMU, 20), (IMAGE, 10)]


def test_flush_releases_everything_at_the_end(sync):
    sync.add(IMAGE, image(100), 100 * MS)
    assert stamps(sync.flush()) == [(IMAGE, 100)]


def test_config_checks_the_offset_and_wait():
    from brightvo_core.errors import ConfigError

    with pytest.raises(ConfigError, match='time_offset_s'):
        dataclasses.replace(ImuConfig(), time_offset_s=5.0).validate()
    with pytest.raises(ConfigError, match='max_wait_s'):
        dataclasses.replace(ImuConfig(), max_wait_s=-1.0).validate()


@pytest.fixture(scope='module')
def late_imu_bag(tmp_path_factory):
    """Simulate a drive whose IMU stamps run 150 ms behind the camera's (a driver's clock)."""
    from brightvo_core.datasets.simulator.sequence import simulate, SimulationSpec

    out = tmp_path_factory.mktemp('late_imu') / 'sim'
    simulate(SimulationSpec('day', 10.0, seed=9, scale=0.25, compress=True,
                            imu_offset_ms=-150.0, imu_jitter_ms=1.0), out)
    return out / 'sim.mcap'


def test_imu_time_offset_is_what_makes_a_late_imu_usable(late_imu_bag):
    from brightvo_core import runner
    from brightvo_core.config import BrightVOConfig

    def run(offset_s):
        config = runner.bag_extrinsics(late_imu_bag, BrightVOConfig())
        config = dataclasses.replace(config, imu=dataclasses.replace(config.imu,
                                                                     time_offset_s=offset_s))
        result = runner.run_pass(late_imu_bag, config,
                                 runner.make_frontend('geometric', late_imu_bag, config))
        ate = runner.metrics_against(result.states, result.ground_truth, config)['ate_rmse_m']
        return ate, result.counters

    ate_ignored, ignored = run(0.0)
    ate_handled, handled = run(-0.15)
    frames = handled['frames']
    # unhandled, no image ever finds its IMU: each waits its bound and goes on camera-only
    assert ignored['sync images without IMU (waited too long)'] >= frames - 1
    assert ignored['keyframes without IMU'] >= frames - 2
    assert 'sync images without IMU (waited too long)' not in handled
    assert handled.get('keyframes without IMU', 0) == 0
    assert ate_handled < 0.85 * ate_ignored, (ate_handled, ate_ignored)
