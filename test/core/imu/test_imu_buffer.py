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

from brightvo_core.config import ImuConfig
from brightvo_core.imu.buffer import ImuBuffer
from brightvo_core.types import ImuSample
import numpy as np
import pytest

MS = 1_000_000


def sample(t_ms, gyro_z=0.0, accel_x=0.0):
    return ImuSample(int(t_ms * MS), [0.0, 0.0, gyro_z], [accel_x, 0.0, 9.81])


def filled(stamps_ms, config=None):
    buffer = ImuBuffer(config or ImuConfig())
    for t in stamps_ms:
        buffer.add(sample(t, gyro_z=t / 1000.0, accel_x=t / 100.0))
    return buffer


def test_slightly_out_of_order_samples_are_sorted_in():
    buffer = filled([0, 10, 30, 20, 40])
    segment = buffer.between(0, 40 * MS)
    assert [s.t_ns // MS for s in segment.samples] == [0, 10, 20, 30, 40]


def test_duplicates_late_and_absurd_samples_are_dropped_and_counted():
    buffer = filled([0, 10, 20, 200])
    assert not buffer.add(sample(200))  # exact duplicate stamp
    assert not buffer.add(sample(100))  # 100 ms behind the newest: beyond the 50 ms window
    assert not buffer.add(ImuSample(300 * MS, [0, 0, 100.0], [0, 0, 9.81]))  # 100 rad/s
    assert not buffer.add(ImuSample(310 * MS, [0, 0, 0], [500.0, 0, 9.81]))  # 50 g
    assert buffer.counts['duplicate timestamp'] == 1
    assert buffer.counts['older than the reorder window'] == 1
    assert buffer.counts['out of sensor range'] == 2
    assert len(buffer) == 4


def test_between_interpolates_exactly_at_both_ends():
    buffer = filled([0, 10, 20, 30])
    segment = buffer.between(5 * MS, 25 * MS)
    assert [s.t_ns // MS for s in segment.samples] == [5, 10, 20, 25]
    # gyro_z = t/1000 is linear in time, so interpolation is exact
    np.testing.assert_allclose([s.gyro_rad_s[2] for s in segment.samples],
                               [0.005, 0.010, 0.020, 0.025])
    np.testing.assert_allclose(segment.samples[-1].accel_m_s2[0], 0.25)


def test_a_segment_turns_by_the_gyro_it_holds():
    """R_imu0_imu1 of a turn at a steady rate: exp(w t), whatever the samples' spacing."""
    from brightvo_core.geometry import so3_exp

    w = np.array([0.3, -0.2, 1.1])
    buffer = ImuBuffer(ImuConfig())
    for t in [0, 4, 9, 15, 20, 27, 33]:
        buffer.add(ImuSample(t * MS, w, [0.0, 0.0, 9.81]))
    segment = buffer.between(2 * MS, 30 * MS)
    np.testing.assert_allclose(segment.rotation(), so3_exp(w * 0.028), atol=1e-12)
    np.testing.assert_allclose(buffer.between(2 * MS, 3 * MS).rotation(),
                               so3_exp(w * 0.001), atol=1e-12)


def test_between_needs_coverage_at_both_ends():
    buffer = filled([10, 20, 30])
    assert buffer.between(5 * MS, 25 * MS) is None
    assert buffer.between(15 * MS, 35 * MS) is None
    assert buffer.between(20 * MS, 20 * MS) is None
    assert buffer.between(10 * MS, 30 * MS) is not None


def test_gap_is_visible_in_the_segment():
    buffer = filled([0, 5, 10, 300, 305])
    assert buffer.between(0, 305 * MS).max_gap_ns == 290 * MS


def test_discard_keeps_the_sample_needed_for_interpolation():
    buffer = filled([0, 10, 20, 30])
    buffer.discard_before(25 * MS)
    assert buffer.oldest_ns == 20 * MS
    assert buffer.between(25 * MS, 30 * MS) is not None


def test_memory_is_bounded_without_consumers():
    buffer = ImuBuffer(ImuConfig(), max_age_s=1.0)
    for i in range(5000):  # 25 s at 200 Hz
        buffer.add(sample(i * 5))
    assert len(buffer) <= 202
    assert buffer.newest_ns == 4999 * 5 * MS


@pytest.mark.parametrize('window_s', [0.0, 0.2])
def test_reorder_window_is_configurable(window_s):
    buffer = filled([0, 100], ImuConfig(reorder_window_s=window_s))
    assert buffer.add(sample(50)) is (window_s >= 0.05)


def test_a_clock_jumping_back_clears_the_buffer_instead_of_dropping_everything():
    buffer = filled([0, 5, 3000, 3005])
    assert buffer.add(sample(10))  # 3 s back: a bag loop, not a late sample
    assert buffer.counts['time jumps back'] == 1
    assert len(buffer) == 1 and buffer.newest_ns == 10 * MS
