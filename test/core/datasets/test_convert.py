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

"""`brightvo convert`: KITTI odometry (real frames from ../shared) and KiC4R (simulated)."""

from bag_helpers import read_back
from brightvo_core.cli import main
from brightvo_core.datasets.convert import convert_sequence
from brightvo_core.datasets.kitti import KittiSequence, read_imu_file
from brightvo_core.datasets.simulator.sequence import simulate, SimulationSpec
from brightvo_core.errors import DatasetError
from brightvo_core.evaluation.trajectory import read_kitti, read_times
from brightvo_core.types import CameraIntrinsics, ImageFrame, ImuSample, OdometrySample
from conftest import shared_path
import cv2
import numpy as np
import pytest

IDENTITY = '1 0 0 0 0 1 0 0 0 0 1 0'
P_ROW = '718.856 0 607.1928 0 0 718.856 185.2157 0 0 0 1 0'


def test_real_kitti_snippet_converts_with_counts_intrinsics_and_stamps(kitti_head, tmp_path):
    out = tmp_path / 'kitti01.mcap'
    assert main(['convert', 'kitti', '--odometry', str(kitti_head), '--sequence', '01',
                 '--out', str(out)]) == 0
    values = read_back(out)
    assert len(values['/camera/image_raw']) == 51
    assert len(values['/camera/right/image_raw']) == 51
    assert len(values['/ground_truth/odom']) == 51
    left, right = values['/camera/camera_info'][0], values['/camera/right/camera_info'][0]
    assert (left.fx, left.cx, left.cy) == (718.856, 607.1928, 185.2157)
    assert (left.width, left.height) == (1241, 376)
    assert right.baseline_m == pytest.approx(386.1448 / 718.856)
    stamps = [f.t_ns for f in values['/camera/image_raw']]
    np.testing.assert_array_equal(stamps, read_times(kitti_head / 'sequences/01/times.txt'))
    image = values['/camera/image_raw'][7].image
    original = cv2.imread(str(kitti_head / 'sequences/01/image_0/000007.png'),
                          cv2.IMREAD_UNCHANGED)
    np.testing.assert_array_equal(image, original)
    np.testing.assert_allclose(values['/ground_truth/odom'][0].T_world_body, np.eye(4),
                               atol=1e-6)
    # KITTI poses are camera poses (z forward, x right); ground truth is base_link (REP-103:
    # x forward, y left), so body x = camera z and body y = -camera x
    camera = read_kitti(kitti_head / 'poses' / '01.txt').poses[-1][:3, 3]
    body = values['/ground_truth/odom'][-1].T_world_body[:3, 3]
    np.testing.assert_allclose(body, [camera[2], -camera[0], -camera[1]], atol=1e-6)
    with pytest.raises(SystemExit):
        main(['convert', 'kitti', '--odometry', str(kitti_head), '--sequence', '01',
              '--camera', '1', '--out', str(tmp_path / 'x.mcap')])


def make_kitti(root, n=4, times=None, calib=None, poses=True, missing=()):
    seq = root / 'sequences' / '05'
    (seq / 'image_0').mkdir(parents=True)
    for i in range(n):
        if i not in missing:
            image = np.full((20, 30), 10 * i, np.uint8)
            cv2.imwrite(str(seq / 'image_0' / f'{i:06d}.png'), image)
    (seq / 'times.txt').write_text(times if times is not None else
                                   ''.join(f'{0.1 * i:.6f}\n' for i in range(n)))
    (seq / 'calib.txt').write_text(calib if calib is not None else f'P0: {P_ROW}\n')
    if poses:
        (root / 'poses').mkdir()
        (root / 'poses' / '05.txt').write_text(''.join(f'{IDENTITY}\n' for _ in range(n)))
    return root


def test_synthetic_kitti_layout_converts(tmp_path):
    root = make_kitti(tmp_path / 'kitti')
    counts = convert_sequence(KittiSequence(root, '05'), tmp_path / 'out')
    assert counts['/camera/image_raw'] == 4 and counts['/ground_truth/odom'] == 4
    assert '/imu/data' not in counts and '/camera/right/image_raw' not in counts
    values = read_back(tmp_path / 'out')
    assert values['/camera/image_raw'][3].image.max() == 30


@pytest.mark.parametrize('kwargs, message', [
    ({'times': '0.0\n0.1\n'}, r'times\.txt: 2 timestamps for 4 images'),
    ({'times': '0.0\n0.1\n0.05\n0.3\n'}, r'times\.txt:3: .*does not increase'),
    ({'calib': f'P1: {P_ROW}\n'}, r'calib\.txt: no P0 row'),
    ({'calib': 'P0: 1 2 3\n'}, r'calib\.txt:1: row P0 has 3 values'),
])
def test_bad_kitti_layouts_name_file_and_line(tmp_path, kwargs, message):
    root = make_kitti(tmp_path / 'kitti', **kwargs)
    with pytest.raises(DatasetError, match=message):
        KittiSequence(root, '05')


def test_missing_image_named_in_times_fails_without_a_half_written_bag(tmp_path):
    root = make_kitti(tmp_path / 'kitti', n=4, missing=(2,))
    (root / 'sequences/05/image_0/000003.png').rename(root / 'sequences/05/image_0/000002.png')
    cv2.imwrite(str(root / 'sequences/05/image_0/000003.png'), np.zeros((1, 1)))
    (root / 'sequences/05/image_0/000003.png').write_bytes(b'not a png')
    with pytest.raises(DatasetError, match=r'000003\.png: missing or not a readable image'):
        convert_sequence(KittiSequence(root, '05'), tmp_path / 'out.mcap')
    assert not (tmp_path / 'out.mcap').exists()
    assert [p.name for p in tmp_path.iterdir()] == ['kitti']


def test_missing_sequence_folder(tmp_path):
    with pytest.raises(DatasetError, match='no such sequence folder'):
        KittiSequence(tmp_path, '07')


@pytest.fixture(scope='module')
def kic4r(tmp_path_factory):
    out = tmp_path_factory.mktemp('kic4r') / 'seq'
    simulate(SimulationSpec('dusk', duration_s=2.0, seed=5, scale=0.2), out)
    return out


def test_kic4r_layout_with_imu_converts(kic4r, tmp_path):
    out = tmp_path / 'kic4r.mcap'
    assert main(['convert', 'kic4r', str(kic4r), '--out', str(out), '--compress']) == 0
    values = read_back(out)
    imu_file = read_imu_file(kic4r / 'sequences/00/imu.txt')
    assert len(values['/imu/data']) == len(imu_file) == 401
    assert all(isinstance(s, ImuSample) for s in values['/imu/data'])
    assert len(values['/camera/image_raw/compressed']) == 20
    assert isinstance(values['/camera/image_raw/compressed'][0], ImageFrame)
    assert isinstance(values['/camera/camera_info'][0], CameraIntrinsics)
    assert isinstance(values['/ground_truth/odom'][0], OdometrySample)
    frames = {t.child_frame for t in values['/tf_static'][0]}
    assert frames == {'camera_0_optical', 'camera_1_optical', 'imu'}
    assert main(['convert', 'kic4r', str(kic4r), '--out', str(out)]) == 2  # exists


@pytest.mark.parametrize('row, message', [
    ('1.0 0 0 0 0 0\n', r'imu\.txt:2: expected 7 values'),
    ('0.5 0 0 0 0 0 9.8\n', r'imu\.txt:2: timestamp 0\.5 does not increase'),
    ('2.0 0 nan 0 0 0 9.8\n', r'imu\.txt:2: NaN or inf'),
])
def test_bad_imu_files_name_file_and_line(tmp_path, row, message):
    path = tmp_path / 'imu.txt'
    path.write_text('1.0 0 0 0 0 0 9.8\n' + row)
    with pytest.raises(DatasetError, match=message):
        read_imu_file(path)


def test_converted_kitti_runs_camera_only(kitti_head, tmp_path, capsys):
    import json

    bag = tmp_path / 'kitti01.mcap'
    assert main(['convert', 'kitti', '--odometry', str(kitti_head), '--sequence', '01',
                 '--compress', '--out', str(bag)]) == 0
    assert main(['run', str(bag), '--out', str(tmp_path / 'run')]) == 0
    assert 'no IMU samples' in capsys.readouterr().out
    metrics = json.loads((tmp_path / 'run' / 'metrics.json').read_text())
    assert metrics['fused']['n_poses'] >= 49  # stereo VO chaining from the first frame pair
    assert metrics['fused']['ate_rmse_m'] < 5.0  # 5 s of highway at ~20 m/s


SENSOR_YAML = """%YAML:1.0
sensor_type: camera
T_BS:
  cols: 4
  rows: 4
  data: [0.0148655429818, -0.999880929698, 0.00414029679422, -0.0216401454975,
         0.999557249008, 0.0149672133247, 0.025715529948, -0.064676986768,
         -0.0257744366974, 0.00375618835797, 0.999660727178, 0.00981073058949,
         0.0, 0.0, 0.0, 1.0]
rate_hz: 20
resolution: [32, 24]
camera_model: pinhole
intrinsics: [458.654, 457.296, 367.215, 248.375]
distortion_model: radtan
distortion_coefficients: [-0.28340811, 0.07395907, 0.00019359, 1.76187114e-05]
"""


def make_euroc(root, n=5, imu_rows=None, sensor=SENSOR_YAML, missing=()):
    cam = root / 'mav0' / 'cam0'
    (cam / 'data').mkdir(parents=True)
    (cam / 'sensor.yaml').write_text(sensor)
    t0 = 1403636579763555584
    rows = ['#timestamp [ns],filename']
    for i in range(n):
        t = t0 + i * 50_000_000
        rows.append(f'{t},{t}.png')
        if i not in missing:
            cv2.imwrite(str(cam / 'data' / f'{t}.png'), np.full((24, 32), 20 * i, np.uint8))
    (cam / 'data.csv').write_text('\n'.join(rows) + '\n')
    imu = root / 'mav0' / 'imu0'
    imu.mkdir()
    if imu_rows is None:
        imu_rows = [f'{t0 + i * 5_000_000},0.01,0.02,0.03,9.8,0.1,0.2' for i in range(n * 10)]
    (imu / 'data.csv').write_text('#timestamp,w_x,w_y,w_z,a_x,a_y,a_z\n'
                                  + '\n'.join(imu_rows) + '\n')
    gt = root / 'mav0' / 'state_groundtruth_estimate0'
    gt.mkdir()
    (gt / 'data.csv').write_text('#timestamp,p,q,v,bw,ba\n' + ''.join(
        f'{t0 + i * 5_000_000},{0.01 * i},0,0,1,0,0,0,0,0,0,0,0,0,0,0,0\n'
        for i in range(n * 10)))
    return root / 'mav0'


def test_euroc_layout_converts_with_imu_intrinsics_and_extrinsics(tmp_path):
    mav0 = make_euroc(tmp_path / 'euroc')
    out = tmp_path / 'euroc.mcap'
    assert main(['convert', 'euroc', str(mav0), '--out', str(out)]) == 0
    values = read_back(out)
    assert len(values['/cam0/image_raw']) == 5 and len(values['/imu0']) == 50
    info = values['/cam0/camera_info'][0]
    assert (info.fx, info.cx, info.width, info.distortion_model) == (458.654, 367.215, 32,
                                                                     'plumb_bob')
    assert values['/cam0/image_raw'][0].t_ns == 1403636579763555584
    statics = {t.child_frame: t.T_parent_child for t in values['/tf_static'][0]}
    assert statics['cam0'][0, 1] == pytest.approx(-0.999880929698)
    np.testing.assert_allclose(statics['imu0'], np.eye(4))  # the IMU messages' frame
    gt = values['/ground_truth/odom']
    assert len(gt) == 5 and gt[2].T_world_body[0, 3] == pytest.approx(0.2)  # 100 ms in


@pytest.mark.parametrize('kwargs, message', [
    ({'imu_rows': ['1403636579763555584,0,0,0,0,0,9.8', '1403636579763555584,0,0,0,0,0,9.8']},
     r'imu0/data\.csv:3: timestamp .* does not increase'),
    ({'imu_rows': ['1403636579763555584,0,0,0,0,9.8']}, r'imu0/data\.csv:2: expected 7'),
    ({'imu_rows': ['1403636579763555584,0,nan,0,0,0,9.8']}, r'imu0/data\.csv:2: NaN'),
    ({'sensor': '%YAML:1.0\nresolution: [32, 24]\n'}, r'sensor\.yaml: missing or malformed'),
])
def test_bad_euroc_inputs_name_file_and_line(tmp_path, kwargs, message):
    from brightvo_core.datasets.euroc import EurocSequence

    mav0 = make_euroc(tmp_path / 'euroc', **kwargs)
    with pytest.raises(DatasetError, match=message):
        convert_sequence(EurocSequence(mav0), tmp_path / 'out.mcap')
    assert not (tmp_path / 'out.mcap').exists()


def test_missing_euroc_image_is_named(tmp_path):
    from brightvo_core.datasets.euroc import EurocSequence

    mav0 = make_euroc(tmp_path / 'euroc', missing=(3,))
    with pytest.raises(DatasetError, match=r'\.png: missing or not a readable image'):
        convert_sequence(EurocSequence(mav0), tmp_path / 'out.mcap')


def test_real_euroc_converts_both_cameras_rectified_and_its_ground_truth(tmp_path):
    from brightvo_core.camera import stereo_cameras

    mav0 = shared_path('euroc_V1_01_micro', 'mav0')
    out = tmp_path / 'euroc.mcap'
    assert main(['convert', 'euroc', str(mav0), '--out', str(out)]) == 0
    values = read_back(out)
    assert len(values['/cam0/image_raw']) == len(values['/cam1/image_raw']) == 95
    left, right = values['/cam0/camera_info'][0], values['/cam1/camera_info'][0]
    # raw K and D (k3 = 0 added), the rectification in R and P, as a stereo calibration has it
    assert left.distortion_model == 'plumb_bob' and left.distortion[0] == -0.28340811
    assert len(left.distortion) == 5 and left.fx == 458.654
    assert right.baseline_m == pytest.approx(0.1101, abs=2e-4)  # |t| between the two T_BS
    assert stereo_cameras(left, right) is not None
    statics = {t.child_frame: t.T_parent_child for t in values['/tf_static'][0]}
    assert statics['cam1'][1, 3] == pytest.approx(0.0453689425024)
    gt = values['/ground_truth/odom']
    assert len(gt) == 95 and gt[0].T_world_body[0, 3] == pytest.approx(0.878895)
