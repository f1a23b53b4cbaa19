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

"""`brightvo convert kitti --raw`: OXTS as IMU and NavSatFix, T_cam_imu, the devkit frame table."""

import datetime

from bag_helpers import read_back
from brightvo_core.cli import main
from brightvo_core.datasets.kitti import KittiSequence
from brightvo_core.datasets.kitti_raw import KittiOdometryWithRaw, ODOMETRY_TO_RAW
from brightvo_core.errors import DatasetError
from brightvo_core.geometry import make_transform, so3_exp
from conftest import shared_path
import cv2
import numpy as np
import pytest

P_ROW = '718.856 0 607.1928 0 0 718.856 185.2157 0 0 0 1 0'
IDENTITY = '1 0 0 0 0 1 0 0 0 0 1 0'
START = datetime.datetime(2011, 9, 30, 12, 0, 0)
T_VELO_IMU = make_transform(so3_exp([0.0, 0.0, 0.01]), [-0.81, 0.32, -0.80])
T_CAM_VELO = make_transform(so3_exp([-1.2, 1.2, -1.2]), [-0.004, -0.076, -0.27])
R_RECT = so3_exp([0.001, -0.002, 0.003])


def stamp(seconds):
    t = START + datetime.timedelta(seconds=seconds)
    return t.strftime('%Y-%m-%d %H:%M:%S.%f') + '000'


def rt_file(path, T):
    path.write_text('calib_time: 25-May-2012 16:47:16\n'
                    f'R: {" ".join(map(str, T[:3, :3].ravel()))}\n'
                    f'T: {" ".join(map(str, T[:3, 3]))}\n')


def make_odometry(root, sequence='08', n=6):
    seq = root / 'sequences' / sequence
    (seq / 'image_0').mkdir(parents=True)
    for i in range(n):
        cv2.imwrite(str(seq / 'image_0' / f'{i:06d}.png'), np.full((20, 30), 9 * i, np.uint8))
    (seq / 'times.txt').write_text(''.join(f'{0.1 * i:.6f}\n' for i in range(n)))
    (seq / 'calib.txt').write_text(f'P0: {P_ROW}\n')
    (root / 'poses').mkdir()
    (root / 'poses' / f'{sequence}.txt').write_text(f'{IDENTITY}\n' * n)
    return root


def make_drive(root, name='2011_09_30_drive_0028', frames=1108, oxts_hz=10.0, kind='sync',
               bad_line=None):
    date = root / '2011_09_30'
    sync = date / f'{name}_sync'
    (sync / 'image_00').mkdir(parents=True, exist_ok=True)
    (sync / 'image_00' / 'timestamps.txt').write_text(
        ''.join(f'{stamp(0.1 * k + 0.003)}\n' for k in range(frames)))
    rt_file(date / 'calib_imu_to_velo.txt', T_VELO_IMU)
    rt_file(date / 'calib_velo_to_cam.txt', T_CAM_VELO)
    (date / 'calib_cam_to_cam.txt').write_text(
        f'R_rect_00: {" ".join(map(str, R_RECT.ravel()))}\n')
    drive = date / f'{name}_{kind}'
    (drive / 'oxts' / 'data').mkdir(parents=True)
    n = int(frames * oxts_hz / 10.0)
    times = [k / oxts_hz + 0.005 for k in range(n)]
    (drive / 'oxts' / 'timestamps.txt').write_text(''.join(f'{stamp(t)}\n' for t in times))
    for k, t in enumerate(times):
        # gyro x carries the camera frame the packet belongs to, so the offset can be checked
        values = [49.0 + 1e-6 * k, 8.4, 110.0] + [0.0] * 8 + [0.1, 0.0, 9.81] + [0.0] * 3 + [
            (t - 0.005) * 1e-2, 0.0, 0.02] + [0.0] * 3 + [0.3, 0.1, 4, 10, 5, 5, 5]
        line = ' '.join(map(str, values if k != bad_line else values[:29]))
        (drive / 'oxts' / 'data' / f'{k:010d}.txt').write_text(line + '\n')
    return drive


def test_synced_oxts_become_imu_and_gnss_on_the_odometry_clock(tmp_path):
    odometry, drive = make_odometry(tmp_path / 'odo'), make_drive(tmp_path / 'raw')
    out = tmp_path / 'seq08.mcap'
    assert main(['convert', 'kitti', '--odometry', str(odometry), '--sequence', '08', '--raw',
                 str(drive), '--out', str(out)]) == 0
    values = read_back(out)
    imu, fixes = values['/imu/data'], values['/gnss/fix']
    # packets of raw frames 1100..1107 (the drive ends there; up to 1 s past the last frame is
    # kept), none of the 1100 before times.txt's zero
    assert len(imu) == len(fixes) == 8
    first = imu[0]
    assert first.t_ns == 2_000_000  # 5 ms after the frame, minus the camera's 3 ms
    assert np.isclose(first.gyro_rad_s[0], 110.0 * 1e-2)  # raw frame 1100, not frame 0
    assert np.allclose(first.accel_m_s2, [0.1, 0.0, 9.81])
    assert np.isclose(fixes[0].latitude_deg, 49.0 + 1.1e-3) and fixes[0].altitude_m == 110.0
    assert np.isclose(fixes[0].position_covariance_enu[0, 0], 0.09)
    tf = {(t.parent_frame, t.child_frame): t.T_parent_child for t in values['/tf_static'][0]}
    sequence = KittiSequence(odometry, '08')
    T_cam_imu = make_transform(R_RECT, [0, 0, 0]) @ T_CAM_VELO @ T_VELO_IMU
    np.testing.assert_allclose(tf['base_link', 'imu'], sequence.T_body_cam @ T_cam_imu,
                               atol=1e-9)


def test_unsynced_extract_gives_the_100_hz_imu(tmp_path):
    odometry = make_odometry(tmp_path / 'odo')
    make_drive(tmp_path / 'raw', frames=1130)
    extract = make_drive(tmp_path / 'raw', frames=1130, oxts_hz=100.0, kind='extract')
    sequence = KittiOdometryWithRaw(KittiSequence(odometry, '08'), extract)
    stamps = np.array([s.t_ns for s in sequence.imu()])
    assert 150 <= len(stamps) <= 160 and np.allclose(np.diff(stamps), 10_000_000, atol=2_000)
    assert len(sequence) == 6 and sequence.intrinsics.fx == 718.856


@pytest.mark.parametrize('kwargs, sequence, words', [
    ({'name': '2011_09_30_drive_0027'}, '08', 'comes from drive 2011_09_30_drive_0028'),
    ({'frames': 1103}, '08', '1103 camera stamps, sequence 08 needs raw frames 1100..5170'),
    ({'bad_line': 1101}, '08', r'0000001101\.txt: expected one line of 30 values'),
    ({}, '11', 'only 00-10 come from KITTI raw drives'),
])
def test_bad_raw_inputs_are_named(tmp_path, kwargs, sequence, words):
    odometry = make_odometry(tmp_path / 'odo', sequence)
    drive = make_drive(tmp_path / 'raw', **kwargs)
    with pytest.raises(DatasetError, match=words):
        KittiOdometryWithRaw(KittiSequence(odometry, sequence), drive)


def test_missing_calibration_is_named(tmp_path):
    odometry, drive = make_odometry(tmp_path / 'odo'), make_drive(tmp_path / 'raw')
    (drive.parent / 'calib_imu_to_velo.txt').unlink()
    with pytest.raises(DatasetError, match=r'calib_imu_to_velo\.txt: missing'):
        KittiOdometryWithRaw(KittiSequence(odometry, '08'), drive)


def test_devkit_table_matches_the_official_ground_truth_lengths():
    folder = shared_path('trajectories', 'kitti_gt_with_times')
    for sequence, (_, first, last) in ODOMETRY_TO_RAW.items():
        rows = [line for line in (folder / f'{sequence}.txt').read_text().splitlines()
                if line.strip()]
        assert len(rows) == last - first + 1, sequence
    assert ODOMETRY_TO_RAW['08'][1] == 1100
