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

from brightvo_core.errors import DatasetError
from brightvo_core.evaluation.trajectory import (
    ns_to_seconds_str,
    read_kitti,
    read_times,
    read_tum,
    seconds_to_ns,
    Trajectory,
    write_kitti,
    write_tum,
)
import numpy as np
import pytest
from trajectory_helpers import wiggly

IDENTITY_ROW = '1 0 0 0 0 1 0 0 0 0 1 0\n'


def test_tum_round_trip_keeps_stamps_exactly_and_poses(tmp_path):
    traj = wiggly(50)
    traj = Trajectory(traj.poses, traj.stamps_ns + 1_305_031_102_175_304_123)
    write_tum(traj, tmp_path / 'a.tum')
    back = read_tum(tmp_path / 'a.tum')
    np.testing.assert_array_equal(back.stamps_ns, traj.stamps_ns)
    np.testing.assert_allclose(back.poses, traj.poses, atol=1e-8)


def test_kitti_round_trip_with_times_file(tmp_path):
    traj = wiggly(30)
    write_kitti(traj, tmp_path / 'poses.txt', tmp_path / 'times.txt')
    back = read_kitti(tmp_path / 'poses.txt', tmp_path / 'times.txt')
    np.testing.assert_array_equal(back.stamps_ns, traj.stamps_ns)
    np.testing.assert_allclose(back.poses, traj.poses, atol=1e-8)
    assert read_kitti(tmp_path / 'poses.txt').stamps_ns is None


def test_kitti_with_leading_timestamp_column(tmp_path):
    path = tmp_path / 'gt.txt'
    path.write_text('0.0 ' + IDENTITY_ROW + '0.103 1 0 0 5 0 1 0 0 0 0 1 0\n')
    traj = read_kitti(path)
    assert traj.stamps_ns.tolist() == [0, 103_000_000]
    assert traj.positions[1].tolist() == [5.0, 0.0, 0.0]


def test_seconds_parse_exactly():
    assert seconds_to_ns('1305031102.175304') == 1_305_031_102_175_304_000
    assert seconds_to_ns('1.0e-9') == 1
    assert ns_to_seconds_str(-1_500_000_000) == '-1.500000000'


def test_write_is_atomic_when_it_fails(tmp_path):
    path = tmp_path / 'out.tum'
    path.write_text('previous content\n')
    with pytest.raises(DatasetError):
        write_tum(Trajectory(np.eye(4)[None]), path)  # no stamps: cannot be TUM
    assert path.read_text() == 'previous content\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['out.tum']


@pytest.mark.parametrize('content, message', [
    (IDENTITY_ROW + '1 0 0 0 0 1 0 0 0 0 1\n', r'p\.txt:2: expected 12 values, got 11'),
    (IDENTITY_ROW + '1 0 0 nan 0 1 0 0 0 0 1 0\n', r'p\.txt:2: NaN or inf'),
    (IDENTITY_ROW + '1 0 0 x 0 1 0 0 0 0 1 0\n', r'p\.txt:2: not a number'),
    ('2 0 0 0 0 1 0 0 0 0 1 0\n', r'p\.txt:1: rotation part is not a rotation'),
    ('', r'p\.txt: no poses'),
    ('1.0 ' + IDENTITY_ROW + '0.5 ' + IDENTITY_ROW,
     r'p\.txt:2: timestamp 0\.5.* does not increase'),
])
def test_bad_kitti_rows_name_file_and_line(tmp_path, content, message):
    path = tmp_path / 'p.txt'
    path.write_text(content)
    with pytest.raises(DatasetError, match=message):
        read_kitti(path)


def test_times_file_must_match_pose_count(tmp_path):
    (tmp_path / 'p.txt').write_text(IDENTITY_ROW * 3)
    (tmp_path / 't.txt').write_text('0.0\n0.1\n')
    with pytest.raises(DatasetError, match=r't\.txt: 2 timestamps for 3 poses'):
        read_kitti(tmp_path / 'p.txt', tmp_path / 't.txt')
    (tmp_path / 't.txt').write_text('0.0\n0.2\n0.1\n')
    with pytest.raises(DatasetError, match=r't\.txt:3: .*does not increase'):
        read_times(tmp_path / 't.txt')


@pytest.mark.parametrize('content, message', [
    ('1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 1\n', r'a\.tum:2: expected 8 values'),
    ('# comment\n1.0 0 0 0 0 0 0 1\n1.0 0 0 0 0 0 0 1\n', r'a\.tum:3: .*does not increase'),
    ('1.0 0 0 inf 0 0 0 1\n', r'a\.tum:1: NaN or inf'),
    ('1.0 0 0 0 0 0 0 0\n', r'a\.tum:1: zero quaternion'),
])
def test_bad_tum_rows_name_file_and_line(tmp_path, content, message):
    path = tmp_path / 'a.tum'
    path.write_text(content)
    with pytest.raises(DatasetError, match=message):
        read_tum(path)


def test_missing_and_binary_files(tmp_path):
    with pytest.raises(DatasetError, match='file not found'):
        read_tum(tmp_path / 'nope.tum')
    binary = tmp_path / 'blob.txt'
    binary.write_bytes(b'\xff\xfe\x00\x81' * 10)
    with pytest.raises(DatasetError, match='blob.txt: cannot read as text'):
        read_kitti(binary)
