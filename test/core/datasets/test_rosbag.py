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

"""Real bags written into tmp_path in both storage formats, read back here and by mcap."""

from brightvo_core.datasets.rosbag import BagReader, BagWriter
from brightvo_core.errors import DatasetError
from brightvo_core.geometry import make_transform, so3_exp
from brightvo_core.types import (
    CameraIntrinsics,
    GnssFix,
    ImageFrame,
    ImuSample,
    OdometrySample,
    StampedTransform,
)
import numpy as np
import pytest
import yaml

S = 1_000_000_000
INTRINSICS = CameraIntrinsics(32, 24, 30.0, 30.0, 16.0, 12.0, frame_id='camera_optical')
OUTPUTS = ['bag.mcap', 'bag.db3', 'mcap_dir', 'sqlite_dir']


def write_sample_bag(path, storage='mcap', n_images=5):
    """
    Write images at 10 Hz, IMU at 100 Hz, GNSS, ground truth and tf_static.

    They are written topic by topic, not in time order, so the reader has to merge.
    """
    rng = np.random.default_rng(0)
    with BagWriter(path, storage=storage) as bag:
        enc = bag.encoder
        T_base_cam = make_transform(so3_exp([-np.pi / 2, 0, -np.pi / 2]), [1.0, 0.0, 1.5])
        bag.write('/tf_static', 0, enc.tf([StampedTransform(0, 'base_link', 'camera_optical',
                                                            T_base_cam)]))
        for i in range(n_images * 10):
            t = S + i * S // 100
            bag.write('/imu', t, enc.imu(ImuSample(t, [0, 0, 0.01 * i], [0.1, 0, 9.81])))
        for i in range(n_images):
            t = S + i * S // 10
            frame = ImageFrame(t, rng.integers(0, 255, (24, 32), dtype=np.uint8),
                               frame_id='camera_optical')
            bag.write('/camera/image_raw', t, enc.image(frame))
            bag.write('/camera/image_raw/compressed', t, enc.compressed_image(frame))
            bag.write('/camera/camera_info', t, enc.camera_info(t, INTRINSICS))
            bag.write('/gnss/fix', t, enc.navsatfix(GnssFix(t, 48.0 + i * 1e-5, 11.0, 500.0)))
            gt = OdometrySample(t, make_transform(np.eye(3), [i * 1.0, 0, 0]), [10.0, 0, 0])
            bag.write('/ground_truth/odom', t, enc.odometry_sample(gt))
    return path


def storage_for(name):
    return 'sqlite3' if name in ('bag.db3', 'sqlite_dir') else 'mcap'


@pytest.mark.parametrize('name', OUTPUTS)
def test_round_trip_in_every_storage(tmp_path, name):
    path = write_sample_bag(tmp_path / name, storage_for(name))
    with BagReader(path) as bag:
        topics = bag.topics
        assert topics['/imu'] == ('sensor_msgs/msg/Imu', 50)
        assert topics['/camera/image_raw'] == ('sensor_msgs/msg/Image', 5)
        messages = list(bag.messages())
    times = [m.log_t_ns for m in messages]
    assert times == sorted(times)  # merged across topics in bag time order
    by_topic = {}
    for m in messages:
        by_topic.setdefault(m.topic, []).append(m.value)
    assert [type(v).__name__ for v in (by_topic['/imu'][0], by_topic['/camera/image_raw'][0],
                                       by_topic['/camera/image_raw/compressed'][0],
                                       by_topic['/camera/camera_info'][0],
                                       by_topic['/gnss/fix'][0],
                                       by_topic['/ground_truth/odom'][0])] == [
        'ImuSample', 'ImageFrame', 'ImageFrame', 'CameraIntrinsics', 'GnssFix', 'OdometrySample']
    np.testing.assert_array_equal(by_topic['/camera/image_raw'][3].image,
                                  by_topic['/camera/image_raw/compressed'][3].image)
    assert by_topic['/camera/camera_info'][0] == INTRINSICS
    (static,) = by_topic['/tf_static'][0]
    assert (static.parent_frame, static.child_frame) == ('base_link', 'camera_optical')
    assert by_topic['/imu'][7].t_ns == S + 7 * S // 100
    assert by_topic['/ground_truth/odom'][4].T_world_body[0, 3] == 4.0


def test_topic_filter_and_missing_topic(tmp_path):
    path = write_sample_bag(tmp_path / 'bag.mcap')
    with BagReader(path) as bag:
        assert {m.topic for m in bag.messages(['/imu'])} == {'/imu'}
        assert bag.message_count(['/imu', '/gnss/fix']) == 55
        with pytest.raises(DatasetError, match=r'no topic /camera/left in bag \(it has: '):
            list(bag.messages(['/camera/left']))


def test_bag_reads_back_in_the_independent_mcap_reader(tmp_path):
    mcap_reader = pytest.importorskip('mcap_ros2.reader')
    path = write_sample_bag(tmp_path / 'bag.mcap')
    seen = {}
    with open(path, 'rb') as stream:
        for message in mcap_reader.read_ros2_messages(stream):
            seen.setdefault(message.channel.topic, []).append(message.ros_msg)
    assert len(seen['/imu']) == 50
    image = seen['/camera/image_raw'][0]
    assert (image.width, image.height, image.encoding) == (32, 24, 'mono8')
    assert seen['/imu'][3].linear_acceleration.z == pytest.approx(9.81)
    info = seen['/camera/camera_info'][0]
    assert list(info.k)[:3] == [30.0, 0.0, 16.0]
    assert seen['/tf_static'][0].transforms[0].child_frame_id == 'camera_optical'


def test_tf_static_is_offered_latched(tmp_path):
    path = write_sample_bag(tmp_path / 'dir')
    info = yaml.safe_load((path / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    qos = {t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles']
           for t in info['topics_with_message_count']}
    assert [p['durability'] for p in qos['/tf_static']] == ['transient_local']
    assert qos['/imu'] == []


def test_existing_output_is_refused_unless_overwrite(tmp_path):
    path = write_sample_bag(tmp_path / 'bag.mcap')
    with pytest.raises(DatasetError, match='exists already'):
        write_sample_bag(path)
    with BagWriter(path, overwrite=True) as bag:
        bag.write('/imu', 5, bag.encoder.imu(ImuSample(5, [0, 0, 0], [0, 0, 9.8])))
    with BagReader(path) as bag:
        assert bag.topics == {'/imu': ('sensor_msgs/msg/Imu', 1)}


@pytest.mark.parametrize('name', ['bag.mcap', 'mcap_dir'])
def test_failed_write_leaves_nothing_behind(tmp_path, name):
    with pytest.raises(RuntimeError):
        with BagWriter(tmp_path / name) as bag:
            bag.write('/imu', 5, bag.encoder.imu(ImuSample(5, [0, 0, 0], [0, 0, 9.8])))
            raise RuntimeError('interrupted')
    assert list(tmp_path.iterdir()) == []


def test_missing_non_bag_and_truncated_files(tmp_path):
    with pytest.raises(DatasetError, match='bag not found'):
        BagReader(tmp_path / 'nope.mcap').__enter__()
    text = tmp_path / 'notes.mcap'
    text.write_text('this is not a bag\n' * 20)
    with pytest.raises(DatasetError, match='notes.mcap: not a readable ROS 2 bag'):
        BagReader(text).__enter__()
    unknown = tmp_path / 'bag.bag'
    unknown.write_bytes(b'#ROSBAG V2.0\n')
    with pytest.raises(DatasetError, match='not a readable ROS 2 bag'):
        BagReader(unknown).__enter__()


@pytest.mark.parametrize('fraction', [0.3, 0.6, 0.97])
def test_a_truncated_mcap_gives_its_complete_messages(tmp_path, caplog, fraction):
    from mcap.stream_reader import StreamReader

    good = write_sample_bag(tmp_path / 'good.mcap', n_images=40)
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(good.read_bytes()[: int(good.stat().st_size * fraction)])
    with BagReader(good) as bag:
        everything = [(m.topic, m.log_t_ns) for m in bag.messages()]
    with caplog.at_level('WARNING'), BagReader(cut) as bag:
        read = [(m.topic, m.log_t_ns) for m in bag.messages()]
        counted = bag.message_count()
    warnings = [r.message for r in caplog.records if r.levelname == 'WARNING']
    assert len(warnings) == 1 and 'cut.mcap: cut short' in warnings[0], warnings
    # an independent reader, front to back, until the cut
    independent = set()
    with open(cut, 'rb') as stream:
        try:
            for record in StreamReader(stream).records:
                if type(record).__name__ == 'Message':
                    independent.add(record.log_time)
        except Exception:  # noqa: BLE001 - it stops at the cut, by whatever error
            pass
    assert 0 < len(read) == counted <= len(everything)  # 97 %: only the summary is cut
    assert set(read) <= set(everything)
    assert independent <= {t for _, t in read}  # every complete message, and more
    assert [t for _, t in read] == sorted(t for _, t in read)


def write_bag_with_bad_messages(path):
    with BagWriter(path) as bag:
        enc = bag.encoder
        # the third goes back 5 s (a reorder tolerated: under 0.5 s), the fifth 3 ms
        for i, t in enumerate([10 * S, 20 * S, 15 * S, 30 * S, 30 * S - 3_000_000]):
            bag.write('/imu', 100 + i, enc.imu(ImuSample(t, [0, 0, 0], [0, 0, 9.8])))
        broken = enc.image(ImageFrame(40, np.zeros((4, 4), np.uint8)))
        broken.step = 2  # narrower than the width: invalid
        bag.write('/camera/image_raw', 200, broken)
    return path


def test_bad_messages_raise_with_topic_and_index(tmp_path):
    path = write_bag_with_bad_messages(tmp_path / 'bad.mcap')
    with BagReader(path) as bag:
        with pytest.raises(DatasetError, match=r'topic /imu message #2 .*goes backwards'):
            list(bag.messages())


def test_bad_messages_are_skipped_and_counted_in_skip_mode(tmp_path):
    path = write_bag_with_bad_messages(tmp_path / 'bad.mcap')
    with BagReader(path, on_error='skip') as bag:
        values = [m.value for m in bag.messages()]
    assert [v.t_ns for v in values] == [10 * S, 20 * S, 30 * S, 30 * S - 3_000_000]
    assert bag.stats.skipped == 2
    assert bag.stats.of('/camera/image_raw').skipped == 1
    assert 'step: 2 bytes per row' in bag.stats.of('/camera/image_raw').last_error


def test_asking_for_no_topics_reads_nothing():
    from pathlib import Path

    from brightvo_core.datasets.rosbag import BagReader

    bag = Path(__file__).resolve().parents[3] / 'bags' / 'sim_day.mcap'
    with BagReader(bag) as reader:
        assert list(reader.messages([])) == [] and list(reader.raw_messages([])) == []
        assert next(iter(reader.messages(None))) is not None


def test_write_from_cuts_the_start_and_keeps_what_describes_the_sensors(tmp_path):
    from brightvo_core.datasets.rosbag import write_from

    src = write_sample_bag(tmp_path / 'full.mcap')
    cut_s = 1.25  # the bag starts at 0 (tf_static); images at 1.0 ... 1.4 s
    dst = write_from(src, tmp_path / 'cut.mcap', cut_s)
    cut_ns = int(cut_s * S)
    with BagReader(dst) as reader:
        stamps = {}
        for topic, _, t_ns, _ in reader.raw_messages():
            stamps.setdefault(topic, []).append(t_ns)
    assert stamps['/camera/image_raw'] == [int(1.3 * S), int(1.4 * S)]
    assert min(stamps['/imu']) == cut_ns and len(stamps['/imu']) == 25  # 100 Hz to 1.49 s
    # latched: the sensor descriptions from before the cut come along, at the cut
    assert stamps['/tf_static'] == [cut_ns]
    assert min(stamps['/camera/camera_info']) == cut_ns
    assert len(stamps['/camera/camera_info']) == 5
    with pytest.raises(DatasetError, match='exists'):
        write_from(src, dst, cut_s)
