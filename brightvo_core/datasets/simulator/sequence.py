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
Simulate a whole sequence and write it the way datasets come: KITTI layout plus IMU, and a bag.

Output folder (the KiC4R layout, see docs/datasets.md)::

    sequences/00/image_0/000000.png ...   mono8 frames, left camera
    sequences/00/image_1/000000.png ...   right camera (stereo, 0.54 m baseline as KITTI)
    sequences/00/times.txt                frame times (s)
    sequences/00/calib.txt                P0, P1 (KITTI projections) and T_cam_imu rows
    sequences/00/imu.txt                  t_s gyro(3) rad/s accel(3) m/s^2, IMU frame
    poses/00.txt                          KITTI poses of the camera in the first camera frame
    sim.mcap                              the same as a ROS 2 bag (with ground truth and TF)

The whole folder is written under a temporary name and appears complete or not at all.
"""

from collections import deque
from concurrent.futures import ThreadPoolExecutor
import dataclasses
from dataclasses import asdict, dataclass
import json
from pathlib import Path

from brightvo_core.config import ImuConfig
from brightvo_core.datasets.kitti import depth_png
from brightvo_core.datasets.rosbag import BagWriter
from brightvo_core.datasets.simulator.imu import simulate_imu
from brightvo_core.datasets.simulator.motion import car_drive
from brightvo_core.datasets.simulator.render import CONDITIONS, Renderer
from brightvo_core.datasets.simulator.world import build_world
from brightvo_core.errors import DatasetError
from brightvo_core.evaluation.trajectory import ns_to_seconds_str
from brightvo_core.fileio import atomic_output
from brightvo_core.geometry import invert_transform, make_transform, R_BODY_OPTICAL
from brightvo_core.types import CameraIntrinsics, ImageFrame, OdometrySample, StampedTransform
import cv2
import numpy as np

# KITTI's grey camera: 1241 x 376, f = 718.856 px, 1.65 m above the road
KITTI_INTRINSICS = CameraIntrinsics(1241, 376, 718.856, 718.856, 607.1928, 185.2157,
                                    frame_id='camera_optical')
T_BODY_CAM = make_transform(R_BODY_OPTICAL, [1.0, 0.0, 1.65])
STEREO_BASELINE_M = 0.54
T_BODY_CAM_RIGHT = T_BODY_CAM @ make_transform(np.eye(3), [STEREO_BASELINE_M, 0.0, 0.0])
T_BODY_IMU = np.eye(4)
START_NS = 1_000_000_000  # stamps start at 1 s, so no message has a zero stamp
TOPICS = {'image': '/camera/image_raw', 'camera_info': '/camera/camera_info',
          'right_image': '/camera/right/image_raw',
          'right_camera_info': '/camera/right/camera_info', 'imu': '/imu/data',
          'ground_truth': '/ground_truth/odom', 'tf_static': '/tf_static', 'gnss': '/gnss/fix'}
GNSS_ORIGIN = (48.1375, 11.5755, 520.0)  # the simulated world's x = east, y = north
GNSS_SIGMA_M = (0.5, 0.5, 1.0)


@dataclass(frozen=True)
class SimulationSpec:
    """What to simulate; every field has the default a user gets from `brightvo simulate`."""

    condition: str = 'day'
    duration_s: float = 60.0
    seed: int = 1
    scale: float = 1.0  # image size relative to KITTI's 1241 x 376
    camera_hz: float = 10.0
    imu_hz: float = 200.0
    compress: bool = False
    stereo: bool = True
    gnss_hz: float = 0.0  # > 0: NavSatFix of the antenna (at base_link) with 0.5 m noise
    # real-sensor faults: the IMU stamps on its own clock (offset: IMU stamp minus the
    # camera's for the same instant) with per-sample jitter; the truth is unchanged
    imu_offset_ms: float = 0.0
    imu_jitter_ms: float = 0.0
    # both cameras seen through this plumb_bob lens (k1, k2, p1, p2), in CameraInfo and calib
    distortion: tuple = ()
    # transport faults, in the bag only (the KITTI-layout files stay whole): each image and
    # IMU message lost with this probability, and each one's arrival (log time) late by up
    # to reorder_ms, so messages arrive out of stamp order
    drop_fraction: float = 0.0
    reorder_ms: float = 0.0
    # the left camera's true depth per frame, KITTI-depth style (training targets)
    depth: bool = False

    def validate(self):
        if self.condition not in CONDITIONS:
            raise DatasetError(f'unknown condition {self.condition!r} '
                               f'(one of {", ".join(CONDITIONS)})')
        if not (1.0 <= self.duration_s <= 3600.0):
            raise DatasetError(f'duration {self.duration_s} s outside 1..3600 s')
        if not (0.1 <= self.scale <= 1.0):
            raise DatasetError(f'scale {self.scale} outside 0.1..1')
        if not (self.camera_hz <= self.imu_hz <= 2000.0):
            raise DatasetError(f'IMU rate {self.imu_hz} Hz outside camera rate..2000 Hz')
        if abs(self.imu_offset_ms) > 500.0 or not (
                0.0 <= self.imu_jitter_ms < 500.0 / self.imu_hz):
            raise DatasetError('IMU offset beyond 500 ms, or jitter not below half a sample '
                               f'period ({500.0 / self.imu_hz:.2f} ms)')
        if self.distortion and (len(self.distortion) != 4
                                or max(abs(float(d)) for d in self.distortion) > 1.0):
            raise DatasetError(f'distortion {self.distortion}: expected k1, k2, p1, p2, each '
                               'within +-1')
        if self.depth and self.distortion:
            raise DatasetError('depth maps are written for an undistorted camera only '
                               '(drop the distortion or the depth)')
        if not (0.0 <= self.drop_fraction < 0.5 and 0.0 <= self.reorder_ms <= 1000.0):
            raise DatasetError(f'drop fraction {self.drop_fraction} outside 0..0.5 or reorder '
                               f'{self.reorder_ms} ms outside 0..1000 ms')
        return self

    @property
    def intrinsics(self):
        k = KITTI_INTRINSICS
        s = self.scale
        return CameraIntrinsics(round(k.width * s), round(k.height * s), k.fx * s,
                                k.fy * s, k.cx * s, k.cy * s, 'plumb_bob',
                                (*self.distortion, 0.0) if self.distortion else (),
                                frame_id=k.frame_id)


def _calib_rows(intrinsics):
    K = intrinsics.K
    P0 = np.hstack([K, np.zeros((3, 1))])
    P1 = P0.copy()
    P1[0, 3] = -intrinsics.fx * STEREO_BASELINE_M
    T_cam_imu = invert_transform(T_BODY_CAM) @ T_BODY_IMU

    def row(name, matrix):
        return f'{name}: ' + ' '.join(f'{v:.12e}' for v in matrix.reshape(-1)) + '\n'

    rows = row('P0', P0) + row('P1', P1) + row('T_cam_imu', T_cam_imu[:3])
    if intrinsics.distorted:  # not a KITTI row: plumb_bob k1 k2 p1 p2 k3 of both cameras
        D = np.array(intrinsics.distortion)
        rows += row('D0', D) + row('D1', D)
    return rows


def simulate(spec, out_dir, progress=None, overwrite=False):
    """
    Simulate ``spec`` into ``out_dir``; returns a summary dict.

    ``progress``: an optional callable taking the number of frames done, for a progress bar.
    """
    spec.validate()
    out_dir = Path(out_dir)
    if out_dir.exists() and not overwrite:
        raise DatasetError(f'{out_dir}: exists already (use --overwrite to replace it)')
    motion = car_drive(spec.duration_s, seed=spec.seed)
    imu, _ = simulate_imu(motion, ImuConfig(), spec.imu_hz, T_BODY_IMU, seed=spec.seed + 1,
                          t0_ns=START_NS, initial_gyro_bias_rad_s=(0.004, -0.003, 0.006),
                          initial_accel_bias_m_s2=(0.03, -0.02, 0.04))
    stamped = _imu_clock(imu, spec)
    intrinsics = spec.intrinsics
    renderer = _renderer(spec, motion)
    frame_dt_ns = round(1e9 / spec.camera_hz)
    n_frames = int(spec.duration_s * 1e9 // frame_dt_ns)
    with atomic_output(out_dir) as tmp:
        seq = tmp / 'sequences' / '00'
        (seq / 'image_0').mkdir(parents=True)
        if spec.stereo:
            (seq / 'image_1').mkdir()
        if spec.depth:
            (seq / 'depth_0').mkdir()
        (tmp / 'poses').mkdir()
        with BagWriter(tmp / 'sim.mcap') as bag:
            _write_static(bag, intrinsics)
            if spec.gnss_hz > 0:
                _write_gnss(bag, motion, spec)
            stats = _write_frames(spec, motion, list(zip(imu, stamped, strict=True)), renderer,
                                  bag, seq, tmp, n_frames, frame_dt_ns, progress)
        (seq / 'calib.txt').write_text(_calib_rows(intrinsics))
        # on times.txt's clock (zero at the first frame, as KITTI has it): in absolute time
        # the IMU ran 1 s ahead of the camera in every converted bag
        (seq / 'imu.txt').write_text(
            '# t_s gyro_x gyro_y gyro_z (rad/s) accel_x accel_y accel_z (m/s^2), IMU frame\n'
            + ''.join(f'{ns_to_seconds_str(s.t_ns - START_NS)} '
                      + ' '.join(f'{v:.9f}' for v in (*s.gyro_rad_s, *s.accel_m_s2)) + '\n'
                      for s in stamped))
        summary = {'spec': asdict(spec), 'frames': n_frames, 'imu_samples': len(imu),
                   'width': intrinsics.width, 'height': intrinsics.height, **stats}
        (tmp / 'simulation.json').write_text(json.dumps(summary, indent=2) + '\n')
    return summary


def _renderer(spec, motion):
    return Renderer(build_world(motion, spec.seed), spec.intrinsics, CONDITIONS[spec.condition],
                    seed=spec.seed + 2)


def frames_with_depth(spec, first=0, count=1):
    """
    Yield ``count`` left frames of ``spec``'s drive from frame ``first``, with their truth.

    As (ImageFrame, true depth (H, W) in m, 0 where sky; T_world_cam): the images are those
    ``simulate`` writes for the same spec. For measuring a tracker against the true geometry
    (brightvo_core.evaluation.track_accuracy); the renderer casts pixel (c, r) through
    (c + 0.5, r + 0.5), its ``PIXEL_CENTRE``.
    """
    spec.validate()
    motion = car_drive(spec.duration_s, seed=spec.seed)
    renderer = _renderer(spec, motion)
    frame_dt_ns = round(1e9 / spec.camera_hz)
    for i in range(first, first + count):
        t_ns, T_world_body, velocity = _frame_truth(motion, i, frame_dt_ns)
        T_world_cam = T_world_body @ T_BODY_CAM
        image, depth = renderer.render_with_depth(
            T_world_cam, T_world_body, float(np.linalg.norm(velocity)), (i, 0))
        yield ImageFrame(t_ns, image, 'mono8', spec.intrinsics.frame_id), depth, T_world_cam


def _frame_truth(motion, i, frame_dt_ns):
    """Return frame i's stamp, true body pose and velocity (the one clock of every frame)."""
    t_ns = START_NS + i * frame_dt_ns
    truth = motion.sample([(t_ns - START_NS) / 1e9])
    return t_ns, truth.T_world_body[0], truth.velocity_world_m_s[0]


def _imu_clock(imu, spec):
    """Return the samples as the IMU stamps them: its clock's offset plus jitter (seeded)."""
    if not spec.imu_offset_ms and not spec.imu_jitter_ms:
        return imu
    rng = np.random.default_rng(spec.seed + 4)
    jitter = rng.uniform(-spec.imu_jitter_ms, spec.imu_jitter_ms, len(imu))
    return [dataclasses.replace(s, t_ns=s.t_ns + round((spec.imu_offset_ms + j) * 1e6))
            for s, j in zip(imu, jitter, strict=True)]


def _write_gnss(bag, motion, spec):
    from brightvo_core.geodesy import wgs84_from_enu
    from brightvo_core.types import GnssFix

    rng = np.random.default_rng(spec.seed + 3)
    dt_ns = round(1e9 / spec.gnss_hz)
    cov = np.diag(np.square(GNSS_SIGMA_M))
    for t_ns in range(0, int(spec.duration_s * 1e9), dt_ns):
        p = motion.sample([t_ns / 1e9]).T_world_body[0, :3, 3]
        noisy = p + rng.normal(0.0, 1.0, 3) * np.array(GNSS_SIGMA_M)
        fix = GnssFix(START_NS + t_ns, *wgs84_from_enu(noisy, GNSS_ORIGIN), cov)
        bag.write(TOPICS['gnss'], fix.t_ns, bag.encoder.navsatfix(fix))


def _right_intrinsics(intrinsics):
    return dataclasses.replace(intrinsics, frame_id='camera_right_optical',
                               baseline_m=STEREO_BASELINE_M)


def _write_static(bag, intrinsics):
    tf = [StampedTransform(START_NS, 'base_link', intrinsics.frame_id, T_BODY_CAM),
          StampedTransform(START_NS, 'base_link', 'camera_right_optical', T_BODY_CAM_RIGHT),
          StampedTransform(START_NS, 'base_link', 'imu', T_BODY_IMU)]
    bag.write(TOPICS['tf_static'], START_NS, bag.encoder.tf(tf))


class _Transport:
    """The faults between sensor and bag: lost messages, late arrivals (seeded)."""

    def __init__(self, spec):
        self.spec = spec
        self.rng = np.random.default_rng(spec.seed + 5)
        self.lost = 0

    def arrival_ns(self, t_ns):
        """Log time of a message stamped t_ns, or None when it is lost."""
        if self.spec.drop_fraction and self.rng.random() < self.spec.drop_fraction:
            self.lost += 1
            return None
        late = self.rng.uniform(0.0, self.spec.reorder_ms) if self.spec.reorder_ms else 0.0
        return t_ns + round(late * 1e6)


def _write_image(bag, spec, topic, frame, transport):
    arrival = transport.arrival_ns(frame.t_ns)
    if arrival is None:
        return
    if spec.compress:
        bag.write(topic + '/compressed', arrival, bag.encoder.compressed_image(frame))
    else:
        bag.write(topic, arrival, bag.encoder.image(frame))


def _rendered_frames(spec, motion, renderer, n_frames, frame_dt_ns):
    """
    Yield each frame's stamp, pose, velocity, images and depth, in order.

    Per frame: (t_ns, T_world_body, velocity, left image, right image or None, left depth
    or None).

    The renderer keeps no state between frames, so images render on two threads, the next
    frame's while this one is being written (numpy and OpenCV release the GIL in their loops).
    """
    cameras = [T_BODY_CAM, T_BODY_CAM_RIGHT] if spec.stereo else [T_BODY_CAM]

    def start(pool, i):
        t_ns, T_world_body, velocity = _frame_truth(motion, i, frame_dt_ns)
        speed = float(np.linalg.norm(velocity))
        images = [pool.submit(renderer.render_with_depth, T_world_body @ T_body_cam,
                              T_world_body, speed, (i, camera))
                  for camera, T_body_cam in enumerate(cameras)]
        return t_ns, T_world_body, velocity, images

    with ThreadPoolExecutor(max_workers=2) as pool:
        pending = deque(start(pool, i) for i in range(min(2, n_frames)))
        for i in range(len(pending), n_frames + len(pending)):
            t_ns, T_world_body, velocity, images = pending.popleft()
            if i < n_frames:
                pending.append(start(pool, i))
            (left, depth), *right = [job.result() for job in images]
            yield (t_ns, T_world_body, velocity, left, right[0][0] if right else None,
                   depth if spec.depth else None)


def _write_frames(spec, motion, imu, renderer, bag, seq, root, n_frames, frame_dt_ns,
                  progress):
    enc = bag.encoder
    transport = _Transport(spec)
    times, poses, mean_levels = [], [], []
    imu_next = 0
    T_cam0_world = None
    frames = _rendered_frames(spec, motion, renderer, n_frames, frame_dt_ns)
    for i, (t_ns, T_world_body, velocity, image, right, depth) in enumerate(frames):
        # each sample arrives when it was measured, stamped by the IMU's clock
        while imu_next < len(imu) and imu[imu_next][0].t_ns <= t_ns:
            true, stamped = imu[imu_next]
            arrival = transport.arrival_ns(true.t_ns)
            if arrival is not None:
                bag.write(TOPICS['imu'], arrival, enc.imu(stamped))
            imu_next += 1
        cv2.imwrite(str(seq / 'image_0' / f'{i:06d}.png'), image)
        if depth is not None:
            cv2.imwrite(str(seq / 'depth_0' / f'{i:06d}.png'), depth_png(depth))
        left = ImageFrame(t_ns, image, 'mono8', KITTI_INTRINSICS.frame_id)
        _write_image(bag, spec, TOPICS['image'], left, transport)
        bag.write(TOPICS['camera_info'], t_ns, enc.camera_info(t_ns, spec.intrinsics))
        if right is not None:
            cv2.imwrite(str(seq / 'image_1' / f'{i:06d}.png'), right)
            _write_image(bag, spec, TOPICS['right_image'],
                         ImageFrame(t_ns, right, 'mono8', 'camera_right_optical'), transport)
            bag.write(TOPICS['right_camera_info'], t_ns,
                      enc.camera_info(t_ns, _right_intrinsics(spec.intrinsics)))
        bag.write(TOPICS['ground_truth'], t_ns, enc.odometry_sample(OdometrySample(
            t_ns, T_world_body, velocity, 'world', 'base_link')))
        T_world_cam = T_world_body @ T_BODY_CAM
        T_cam0_world = T_cam0_world if T_cam0_world is not None else invert_transform(
            T_world_cam)
        poses.append(T_cam0_world @ T_world_cam)
        times.append(ns_to_seconds_str(t_ns - START_NS))
        mean_levels.append(float(image.mean()))
        if progress:
            progress(i + 1)
    (seq / 'times.txt').write_text(''.join(f'{t}\n' for t in times))
    (root / 'poses' / '00.txt').write_text(''.join(
        ' '.join(f'{v:.9e}' for v in T[:3].reshape(-1)) + '\n' for T in poses))
    return {'mean_grey_level': float(np.mean(mean_levels)), 'messages_lost': transport.lost}
