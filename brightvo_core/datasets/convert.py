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
Dataset -> ROS 2 bag conversion (``brightvo convert``), streaming and atomic.

Every bag gets: the image topic (Image, or PNG CompressedImage with ``compress``) and the
stereo partner when the dataset has one, CameraInfo with the real intrinsics (the right one's
P holds the baseline), /tf_static (base_link -> cameras, -> imu), the IMU when the dataset has
one, and ground truth as nav_msgs/Odometry. Header stamps are the dataset's own clock.
"""

from brightvo_core.config import TopicsConfig
from brightvo_core.datasets.rosbag import BagWriter
from brightvo_core.errors import DatasetError
from brightvo_core.types import ImuSample, OdometrySample, StampedTransform


def convert_sequence(sequence, out, topics=None, compress=False, overwrite=False,
                     progress=None):
    """Write a KittiSequence (KITTI odometry or KiC4R) to a bag; returns message counts."""
    topics = topics or TopicsConfig()
    truth = sequence.ground_truth()
    imu = sequence.imu()
    if imu and sequence.T_body_imu is None:
        raise DatasetError(f'{sequence.dir / "calib.txt"}: an IMU file but no T_cam_imu row')
    # IMU (and GNSS, from a KITTI raw drive) are interleaved with the frames in time order
    sensors = sorted([(s.t_ns, topics.imu, s) for s in imu] +
                     [(f.t_ns, topics.gnss, f) for f in getattr(sequence, 'gnss', list)()],
                     key=lambda item: (item[0], item[1]))
    with BagWriter(out, overwrite=overwrite) as bag:
        _write_static(bag, sequence, topics, imu[0].frame_id if imu else None)
        next_imu = 0
        for i, (left, right) in enumerate(sequence.frames()):
            while next_imu < len(sensors) and sensors[next_imu][0] <= left.t_ns:
                _write_sensor(bag, *sensors[next_imu])
                next_imu += 1
            _write_camera(bag, topics.image, topics.camera_info, left, sequence.intrinsics,
                          compress)
            if right is not None:
                _write_camera(bag, topics.right_image, topics.right_camera_info, right,
                              sequence.right_intrinsics, compress)
            if truth is not None:
                bag.write(topics.ground_truth, left.t_ns, bag.encoder.odometry_sample(
                    OdometrySample(left.t_ns, truth[i], None, 'world', 'base_link')))
            if progress:
                progress(i + 1)
        for item in sensors[next_imu:]:
            _write_sensor(bag, *item)
        counts = dict(bag.counts)
    return counts


def _write_sensor(bag, t_ns, topic, value):
    message = (bag.encoder.imu(value) if isinstance(value, ImuSample)
               else bag.encoder.navsatfix(value))
    bag.write(topic, t_ns, message)


def _write_camera(bag, image_topic, info_topic, frame, intrinsics, compress):
    if compress:
        bag.write(image_topic + '/compressed', frame.t_ns, bag.encoder.compressed_image(frame))
    else:
        bag.write(image_topic, frame.t_ns, bag.encoder.image(frame))
    bag.write(info_topic, frame.t_ns, bag.encoder.camera_info(frame.t_ns, intrinsics))


def _write_static(bag, sequence, topics, with_imu):
    t0 = int(sequence.stamps_ns[0])
    T_bc = sequence.T_body_cam
    tf = [StampedTransform(t0, 'base_link', sequence.intrinsics.frame_id, T_bc)]
    if sequence.right_intrinsics is not None:
        tf.append(StampedTransform(t0, 'base_link', sequence.right_intrinsics.frame_id,
                                   sequence.T_body_cam_right))
    if with_imu:
        # under the frame the IMU messages name, or readers cannot find it
        tf.append(StampedTransform(t0, 'base_link', with_imu, sequence.T_body_imu))
    bag.write(topics.tf_static, t0, bag.encoder.tf(tf))
