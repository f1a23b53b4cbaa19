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
KITTI raw drives as the IMU and GNSS of a KITTI odometry sequence.

The odometry benchmark's sequences 00-10 are stretches of raw drives; which drive and which
frames is the devkit's table (its readme), kept here as data: odometry frame i is raw frame
``first + i`` of that drive. A raw drive folder (``DATE/DATE_drive_NNNN_sync``, or the
unsynced ``_extract`` beside its ``_sync``) holds ``oxts/data/*.txt`` (30 values per packet:
lat lon alt roll pitch yaw vn ve vf vl vu ax ay az af al au wx wy wz wf wl wu posacc velacc
navstat numsats posmode velmode orimode), ``oxts/timestamps.txt`` and
``image_00/timestamps.txt`` (absolute, ``YYYY-MM-DD HH:MM:SS.fffffffff``); the date folder holds
``calib_imu_to_velo.txt``, ``calib_velo_to_cam.txt`` and ``calib_cam_to_cam.txt``.
Stamps are moved onto the odometry clock: raw camera frame ``first`` is times.txt's first
stamp. The synced OXTS is 10 Hz (one packet per image); the extract's is ~100 Hz with its own
stamps, which is what an IMU factor wants.
"""

import datetime
from pathlib import Path

from brightvo_core.errors import DatasetError
from brightvo_core.evaluation.trajectory import data_lines
from brightvo_core.types import GnssFix, ImuSample
import numpy as np

# devkit readme: odometry sequence -> (raw drive, first raw frame, last raw frame)
ODOMETRY_TO_RAW = {
    '00': ('2011_10_03_drive_0027', 0, 4540),
    '01': ('2011_10_03_drive_0042', 0, 1100),
    '02': ('2011_10_03_drive_0034', 0, 4660),
    '03': ('2011_09_26_drive_0067', 0, 800),
    '04': ('2011_09_30_drive_0016', 0, 270),
    '05': ('2011_09_30_drive_0018', 0, 2760),
    '06': ('2011_09_30_drive_0020', 0, 1100),
    '07': ('2011_09_30_drive_0027', 0, 1100),
    '08': ('2011_09_30_drive_0028', 1100, 5170),
    '09': ('2011_09_30_drive_0033', 0, 1590),
    '10': ('2011_09_30_drive_0034', 0, 1200),
}
OXTS_FIELDS = 30
_ACCEL, _GYRO, _POS_ACCURACY = slice(11, 14), slice(17, 20), 23


def raw_range(sequence):
    """Return (drive, first raw frame, last raw frame) of an odometry sequence."""
    try:
        return ODOMETRY_TO_RAW[str(sequence)]
    except KeyError:
        raise DatasetError(f'sequence {sequence}: only 00-10 come from KITTI raw drives '
                           f'(known: {", ".join(ODOMETRY_TO_RAW)})') from None


def read_raw_timestamps(path):
    """Read a raw timestamps.txt into int ns since the epoch (UTC), checking the order."""
    stamps = []
    for number, fields in data_lines(path):
        text = ' '.join(fields)
        try:
            day, clock = text.split(' ')
            whole, _, fraction = clock.partition('.')
            base = datetime.datetime.strptime(f'{day} {whole}', '%Y-%m-%d %H:%M:%S').replace(
                tzinfo=datetime.timezone.utc)
            ns = int(base.timestamp()) * 10**9 + int((fraction + '000000000')[:9])
        except ValueError:
            raise DatasetError(f'{path}:{number}: expected YYYY-MM-DD HH:MM:SS.fffffffff, got '
                               f'{text!r}') from None
        if stamps and ns < stamps[-1]:
            raise DatasetError(f'{path}:{number}: timestamp goes backwards')
        stamps.append(ns)
    return np.array(stamps, dtype=np.int64)


def read_calib_rt(path, rotation='R', translation='T'):
    """Read a raw calib file's ``R:`` (9) and ``T:`` (3) rows as a 4x4 transform."""
    rows = _calib_rows(path)
    T = np.eye(4)
    try:
        T[:3, :3] = np.reshape(rows[rotation], (3, 3))
        T[:3, 3] = rows[translation]
    except KeyError as err:
        raise DatasetError(f'{path}: no {err.args[0]}: row') from None
    except ValueError:
        raise DatasetError(f'{path}: {rotation} needs 9 values and {translation} 3') from None
    return T


def _calib_rows(path):
    path = Path(path)
    if not path.is_file():
        raise DatasetError(f'{path}: missing (KITTI raw calibration)')
    rows = {}
    for number, fields in data_lines(path):
        name = fields[0].rstrip(':')
        if name == 'calib_time':
            continue
        try:
            rows[name] = np.array([float(v) for v in fields[1:]])
        except ValueError:
            raise DatasetError(f'{path}:{number}: not a number in row {name}') from None
    return rows


class KittiRawDrive:
    """One raw drive's OXTS packets, camera stamps and IMU calibration."""

    def __init__(self, drive_dir):
        self.dir = Path(drive_dir)
        if not (self.dir / 'oxts').is_dir():
            raise DatasetError(f'{self.dir}: no oxts/ folder (expected a KITTI raw drive such '
                               'as 2011_09_30/2011_09_30_drive_0028_sync)')
        self.date_dir = self.dir.parent
        synced = self.dir.with_name(self.dir.name.replace('_extract', '_sync'))
        # the devkit's frame numbers are those of the synced images, also for the extract
        self.camera_stamps_ns = read_raw_timestamps(synced / 'image_00' / 'timestamps.txt')

    @property
    def drive(self):
        """Return the drive's name as the devkit table spells it ('2011_09_30_drive_0028')."""
        return self.dir.name.rsplit('_', 1)[0]

    def T_cam_imu(self):
        """IMU -> rectified left grey camera: R_rect_00 * T_cam_velo * T_velo_imu."""
        T_velo_imu = read_calib_rt(self.date_dir / 'calib_imu_to_velo.txt')
        T_cam_velo = read_calib_rt(self.date_dir / 'calib_velo_to_cam.txt')
        R_rect = np.eye(4)
        cam_to_cam = self.date_dir / 'calib_cam_to_cam.txt'
        if cam_to_cam.exists():
            rows = _calib_rows(cam_to_cam)
            if 'R_rect_00' in rows:
                R_rect[:3, :3] = rows['R_rect_00'].reshape(3, 3)
        return R_rect @ T_cam_velo @ T_velo_imu

    def packets(self):
        """Yield (t_ns absolute, 30 OXTS values) in time order."""
        stamps = read_raw_timestamps(self.dir / 'oxts' / 'timestamps.txt')
        files = sorted((self.dir / 'oxts' / 'data').glob('*.txt'))
        if len(files) != len(stamps):
            raise DatasetError(f'{self.dir / "oxts"}: {len(files)} packets for {len(stamps)} '
                               'timestamps')
        for t_ns, path in zip(stamps, files, strict=True):
            lines = list(data_lines(path))
            if len(lines) != 1 or len(lines[0][1]) != OXTS_FIELDS:
                raise DatasetError(f'{path}: expected one line of {OXTS_FIELDS} values')
            try:
                values = np.array([float(v) for v in lines[0][1]])
            except ValueError:
                raise DatasetError(f'{path}:{lines[0][0]}: not a number') from None
            if not np.all(np.isfinite(values[:_GYRO.stop])):
                raise DatasetError(f'{path}:{lines[0][0]}: NaN or inf value')
            yield int(t_ns), values


class OdometryClock:
    """Raw absolute stamps -> the odometry sequence's times.txt clock."""

    def __init__(self, drive, sequence, odometry_stamps_ns):
        name, first, last = raw_range(sequence)
        if drive.drive != name:
            raise DatasetError(f'{drive.dir}: sequence {sequence} comes from drive {name}, not '
                               f'{drive.drive} (KITTI devkit table)')
        if len(odometry_stamps_ns) > last - first + 1:
            raise DatasetError(f'sequence {sequence} has {len(odometry_stamps_ns)} frames, '
                               f'the devkit maps {last - first + 1} raw frames to it')
        if len(drive.camera_stamps_ns) <= first + len(odometry_stamps_ns) - 1:
            raise DatasetError(f'{drive.dir}: {len(drive.camera_stamps_ns)} camera stamps, '
                               f'sequence {sequence} needs raw frames {first}..{last}')
        self.first = first
        self.offset_ns = int(drive.camera_stamps_ns[first]) - int(odometry_stamps_ns[0])
        self.end_ns = int(odometry_stamps_ns[-1])

    def __call__(self, t_raw_ns):
        return int(t_raw_ns) - self.offset_ns


def raw_measurements(drive, clock, margin_s=1.0):
    """IMU samples and GNSS fixes of the drive within the sequence (+ margin), odometry clock."""
    imu, fixes = [], []
    for t_raw, v in drive.packets():
        t = clock(t_raw)
        if t < 0 or t > clock.end_ns + margin_s * 1e9:
            continue  # before times.txt's zero a stamp would be negative
        imu.append(ImuSample(t, v[_GYRO], v[_ACCEL], 'imu'))
        sigma = max(float(v[_POS_ACCURACY]), 0.05)
        fixes.append(GnssFix(t, float(v[0]), float(v[1]), float(v[2]),
                             np.eye(3) * sigma ** 2, True, 'gnss'))
    return imu, fixes


class KittiOdometryWithRaw:
    """A KittiSequence whose IMU and GNSS come from its raw drive (the left grey camera)."""

    def __init__(self, sequence, drive_dir):
        if sequence.camera != 0:
            raise DatasetError('--raw gives the IMU calibration of the grey left camera: use '
                               '--camera 0')
        self.sequence = sequence
        drive = KittiRawDrive(drive_dir)
        self.clock = OdometryClock(drive, sequence.sequence, sequence.stamps_ns)
        self._imu, self._gnss = raw_measurements(drive, self.clock)
        self.T_body_imu = sequence.T_body_cam @ drive.T_cam_imu()

    def __getattr__(self, name):
        # everything but the IMU, GNSS and T_body_imu is the odometry sequence's
        return getattr(self.sequence, name)

    def __len__(self):
        return len(self.sequence)

    def imu(self):
        return self._imu

    def gnss(self):
        return self._gnss
