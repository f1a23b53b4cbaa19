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
vo_node under real ROS 2 (Jazzy rclpy), as users start it.

Its console script runs in a process of its own, the sample bags are replayed by
``brightvo_play`` from another, paced by the node (``--pace /vo_node/frames``: each image waits
until the node is done with the one before), so that on a machine slower than the camera (CI's,
a loaded one) the node sees the frames `brightvo run` reads; one replay runs in real time,
where frames the node cannot keep up with are dropped and counted.

Every replay checks what a navigation stack relies on: odometry for >= 95 % of the frames,
stamps equal to image stamps and increasing, ``odom`` / ``base_link``, a positive-definite
covariance, and an ATE within 5 % of ``brightvo run``'s (fused_odom) on the same bag, with the
shipped config/sim.yaml. Between them the replays cover reliable and best-effort publishers,
wall clock and /clock + use_sim_time, compressed and raw images, stereo and one camera, no
IMU, and both front ends on the stereo and the monocular bag; each ends by SIGINT or SIGTERM,
which must end the process within 3 s without a traceback.
"""

import dataclasses
import functools
from pathlib import Path
import re
import signal
import subprocess
import tempfile
import time

from brightvo_ros.topics import remappings
from node_harness import (
    BIN,
    Collector,
    image_stamps,
    new_domain,
    NodeProcess,
    odometry_trajectory,
    play,
    ROOT,
    ros_env,
    SIM_REMAPS,
    stamp_ns,
)
import numpy as np
import pytest

rclpy = pytest.importorskip('rclpy', reason='rclpy (ROS 2 Jazzy) is not installed here; '
                                            'this test runs where ROS 2 or its wheels are')

DAY = ROOT / 'bags' / 'sim_day.mcap'
SIM_PARAMS = ROOT / 'config' / 'sim.yaml'
RIGHT = '/camera/right'
ATE_TOLERANCE = 0.05
# ~/frames answers every image, estimated or not: a long timeout costs nothing but waits out
# a slow frame (a one-camera alignment try took 2.6 s on a slow day, past the 0.5 s default)
PACED = ('--pace', '/vo_node/frames', '--pace-timeout', '10')


def subscribed(raw=False, mono=False, imu=True):
    """
    Return ``--wait-for`` with every sample-bag topic the node takes, for brightvo_play.

    All of them, not just the camera's: a subscription matched late loses the first messages
    (the IMU's first 0.5 s lost moved a one-camera moving start from 0.33 to 0.94 m).
    """
    suffix = '' if raw else '/compressed'
    topics = [f'/camera/image_raw{suffix}', '/camera/camera_info']
    if not mono:
        topics += [f'{RIGHT}/image_raw{suffix}', f'{RIGHT}/camera_info']
    return ('--wait-for', *topics, *(['/imu/data'] if imu else []))


@functools.cache
def reference(bag, frontend, mono=False, imu=True):
    """``brightvo run``'s fused_odom ATE on the bag, and the bag's image stamps and truth."""
    mono = mono and frontend != 'brightvo'  # the network is monocular anyway
    from brightvo_core import runner
    from brightvo_core.config import load_config

    config = runner.bag_extrinsics(bag, load_config(SIM_PARAMS))
    if not imu:
        config = dataclasses.replace(config, topics=dataclasses.replace(config.topics,
                                                                        imu='/no/imu'))
    result = runner.run_pass(bag, config, runner.make_frontend(frontend, bag, config,
                                                               mono=mono))
    metrics = runner.metrics_against(result.states, result.ground_truth, config, odom=True)
    return metrics['ate_rmse_m'], result.ground_truth, config, {s.t_ns for s in result.states}


def reference_without(bag, frontend, mono, imu, dropped, tmp_dir):
    """
    Return the reference ATE on the bag without the frames the node dropped as busy.

    A dropped frame makes the next pair span two intervals, which moves the network's ATE a
    lot (15-30 %): the node and `brightvo run` are compared on the same frames.
    """
    from brightvo_core.datasets.rosbag import BagReader, BagWriter

    thinned = Path(tmp_dir) / f'{bag.stem}_without_{len(dropped)}.mcap'
    with BagReader(bag) as reader, BagWriter(thinned, overwrite=True) as writer:
        for topic, msgtype, log_t_ns, raw in reader.raw_messages():
            if 'image' not in topic or log_t_ns not in dropped:
                writer.write(topic, log_t_ns, reader.deserialize(raw, msgtype))
    return reference.__wrapped__(thinned, frontend, mono, imu)[0]


def settle(collector, timeout_s=10.0):
    """Wait until no odometry came for 1 s (the node has caught up)."""
    deadline = time.monotonic() + timeout_s
    count, since = -1, time.monotonic()
    while time.monotonic() < deadline:
        if len(collector.odometry) != count:
            count, since = len(collector.odometry), time.monotonic()
        elif time.monotonic() - since > 1.0:
            return
        time.sleep(0.1)


@pytest.fixture
def domain():
    return new_domain()


@pytest.fixture
def collector(domain):
    c = Collector(domain)
    yield c
    c.close()


def assert_clean_stop(node, sig):
    code, seconds = node.stop(sig)
    assert seconds < 3.0, f'{sig.name}: still running after {seconds:.1f} s\n{node.text}'
    assert code == 0, f'{sig.name}: exit code {code}\n{node.text}'
    assert 'Traceback' not in node.text and 'Exception' not in node.text, node.text


def assert_good_odometry(odometry, stamps, truth, config, reference_ate, label,
                         diagnostics=None, abs_tolerance_m=0.0, rel_tolerance=ATE_TOLERANCE,
                         min_share=0.95):
    from brightvo_core.evaluation.report import evaluate
    from brightvo_core.runner import ground_truth_trajectory

    assert len(odometry) >= min_share * len(stamps), (
        f'{label}: {len(odometry)} of {len(stamps)}; {diagnostics}')
    out = [stamp_ns(m.header.stamp) for m in odometry]
    assert out == sorted(set(out)) and set(out) <= set(stamps), label
    assert {(m.header.frame_id, m.child_frame_id) for m in odometry} == {('odom', 'base_link')}
    for m in odometry[::10] + odometry[-1:]:
        cov = np.asarray(m.pose.covariance).reshape(6, 6)
        assert np.all(np.linalg.eigvalsh(0.5 * (cov + cov.T)) > 0), f'{label}: {cov}'
    ate = evaluate(odometry_trajectory(odometry), ground_truth_trajectory(truth),
                   config.evaluation)['ate_rmse_m']
    assert ate == pytest.approx(reference_ate, rel=rel_tolerance, abs=abs_tolerance_m), (
        f'{label}: node ATE {ate:.3f} m, brightvo run {reference_ate:.3f} m; {diagnostics}')
    return ate


def replay_and_check(domain, collector, label, frontend='geometric', mono=False, imu=True,
                     play_options=(), params=None, stop=signal.SIGINT,
                     rel_tolerance=ATE_TOLERANCE, paced=True):
    exclude = ([RIGHT] if mono else []) + ([] if imu else ['/imu'])
    reference_ate, truth, config, estimated = reference(DAY, frontend, mono, imu)
    collector.clear()
    raw = '--raw' in play_options
    node = NodeProcess(domain, {'frontend': frontend, 'image_transport': 'raw' if raw else
                                'compressed', **(params or {})}, params_file=SIM_PARAMS)
    try:
        collector.wait_ready()
        # the network's own front end takes one camera: the node subscribes no right one
        out = play(domain, DAY, *subscribed(raw, mono or frontend == 'brightvo', imu),
                   *(['--exclude', *exclude] if exclude else []), *play_options,
                   *(PACED if paced else ()))
        if paced:  # ~/frames answered the images (the first may wait for camera_info)
            assert_answered(out, at_most_unanswered=2)
        settle(collector)
        stamps = image_stamps(DAY)
        diagnostics = collector.diagnostics
        if not paced:  # real time: every frame gave odometry or was counted as dropped
            dropped_busy = int(diagnostics.get('frames dropped (busy)', 0))
            assert len(collector.odometry) + dropped_busy >= 0.95 * len(stamps), diagnostics
        # compare on the same frames: busy drops, and a first stereo frame the node starts
        # without (its right camera_info not yet there), move the result by several percent
        dropped = estimated - {stamp_ns(m.header.stamp) for m in collector.odometry}
        if dropped:
            with tempfile.TemporaryDirectory() as tmp:
                reference_ate = reference_without(DAY, frontend, mono, imu, dropped, tmp)
        assert_good_odometry(collector.odometry, stamps, truth, config, reference_ate, label,
                             diagnostics, rel_tolerance=rel_tolerance,
                             min_share=0.95 if paced else 0.5)
        assert_path_follows_odometry(collector, label)
    finally:
        assert_clean_stop(node, stop)
    return node


def assert_answered(player_output, at_most_unanswered):
    """Check that the node's ~/frames answered the paced replay's images."""
    found = re.search(r'(\d+) images went on without an answer', player_output)
    assert found and int(found.group(1)) <= at_most_unanswered, player_output


def assert_path_follows_odometry(collector, label):
    """
    Check that the newest Path holds the odometry poses so far, the newest last.

    Best effort may lose a message of either, so the last few are compared by stamp.
    """
    assert collector.paths, f'{label}: no Path published'
    path = collector.paths[-1]
    odometry = {stamp_ns(m.header.stamp): m.pose.pose.position for m in collector.odometry}
    stamps = [stamp_ns(p.header.stamp) for p in path.poses]
    assert len(stamps) >= 0.9 * len(odometry) and stamps == sorted(stamps), label
    assert path.header.frame_id == 'odom' and path.poses[-1].header.frame_id == 'odom'
    for pose in path.poses[-5:]:
        expected = odometry.get(stamp_ns(pose.header.stamp))
        if expected is not None:
            assert abs(pose.pose.position.x - expected.x) < 1e-9, label


def test_geometric_stereo_reliable_wall_clock_compressed(domain, collector):
    """Also: a QoS override parameter takes effect, ~/reset answers and the node goes on."""
    override = {'qos_overrides./imu/data.subscription.reliability': 'reliable'}
    moved = dict(remappings({'odom': '/brightvo/odom', 'path': '/brightvo/path',
                             'gnss': '/gps/fix'}))
    node = NodeProcess(domain, override, params_file=SIM_PARAMS,
                       remaps={**SIM_REMAPS, **moved})
    try:
        collector.wait_ready()
        from rclpy.qos import ReliabilityPolicy

        infos = collector.node.get_subscriptions_info_by_topic('/imu/data')
        assert [i.qos_profile.reliability for i in infos] == [ReliabilityPolicy.RELIABLE]
        assert collector.diagnostics['publish_tf'].startswith('off (tf2_ros not importable')
        # every topic of the node follows the launch file's table (odom/imu_rate included)
        graph = collector.node
        # its diagnostics can come before the graph lists the node (NodeNameNonExistentError)
        assert collector.wait_for(lambda: 'vo_node' in graph.get_node_names(), 10.0)
        topics = {name for name, _ in graph.get_publisher_names_and_types_by_node('vo_node', '/')
                  + graph.get_subscriber_names_and_types_by_node('vo_node', '/')}
        own = topics - {'/diagnostics', '/rosout', '/parameter_events', '/clock',
                        '/vo_node/frames'}
        assert '/brightvo/odom/imu_rate' in own and own <= set(moved.values()) | set(
            SIM_REMAPS.values()), own
        assert '/vo_node/frames' in topics, topics
    finally:
        assert_clean_stop(node, signal.SIGINT)
    # the one replay in real time (the lightest front end): what the node cannot keep up with
    # it drops and counts, and the odometry of the frames it kept is that of `brightvo run`.
    # An image waits up to 1 s for its IMU here (imu.max_wait_s, 0.1 s shipped): on a starved
    # machine the IMU callbacks fell that far behind, 8 of 200 images went on without their
    # IMU by design, and the ATE moved 12 % (0.614 against 0.546 m)
    replay_and_check(domain, collector, 'geometric stereo', play_options=('--qos', 'reliable'),
                     params={'imu.max_wait_s': 1.0}, paced=False)


def test_geometric_mono_best_effort_sim_time_raw(domain, collector):
    # a 1 s IMU wait, as in the /clock alignment test below: in one full-suite run (session
    # 23) one image of 200 went on without its IMU ('sync images without IMU (waited too
    # long)': all 3981 IMU messages came, late), and one camera's pairwise result moved from
    # 5.59 to 9.17 m; a rerun alone passed
    replay_and_check(domain, collector, 'geometric mono', mono=True,
                     play_options=('--qos', 'best_effort', '--clock', '--raw'),
                     params={'use_sim_time': True, 'imu.max_wait_s': 1.0}, stop=signal.SIGTERM)
    assert collector.diagnostics.get('camera') == 'monocular'


def test_geometric_stereo_without_imu(domain, collector):
    replay_and_check(domain, collector, 'geometric stereo, no IMU', imu=False,
                     play_options=('--qos', 'best_effort'))


def test_network_on_the_stereo_bag_ignores_the_right_camera(domain, collector):
    replay_and_check(domain, collector, 'brightvo, stereo bag', frontend='brightvo',
                     play_options=('--qos', 'best_effort'), stop=signal.SIGTERM)
    assert 'reset: time went backwards' not in collector.diagnostics


def test_network_mono_reliable_sim_time_raw(domain, collector):
    replay_and_check(domain, collector, 'brightvo mono', frontend='brightvo', mono=True,
                     play_options=('--clock', '--raw'), params={'use_sim_time': True})


def test_feature_tracks_stereo_best_effort(domain, collector):
    # in real time: with keyframes by parallax the landmark smoother runs on about half the
    # frames (before them, at 1x 11 of 200 frames were dropped as busy)
    replay_and_check(domain, collector, 'tracks stereo', frontend='tracks',
                     play_options=('--qos', 'best_effort'))
    assert collector.diagnostics.get('camera') == 'stereo'


def test_feature_tracks_mono_sim_time(domain, collector):
    replay_and_check(domain, collector, 'tracks mono', frontend='tracks', mono=True,
                     play_options=('--qos', 'best_effort', '--clock'),
                     params={'use_sim_time': True}, stop=signal.SIGTERM)
    assert collector.diagnostics.get('camera') == 'monocular'


def test_hybrid_stereo(domain, collector):
    # tracks and the network on the same frames: the network loads at start, the right
    # camera is the tracks' (the network's own mode ignores it)
    replay_and_check(domain, collector, 'hybrid stereo', frontend='hybrid',
                     play_options=('--qos', 'best_effort'))
    assert collector.diagnostics.get('camera') == 'stereo'
    assert 'frontend frames the network carried' in collector.diagnostics


def test_feature_tracks_mono_start_while_driving(domain, collector, tmp_path):
    """
    One camera from a moving start: the node aligns first, then goes on.

    An alignment try takes the estimator 0.2-0.9 s (0.7-1.2 s on a loaded machine, 2.6 s on a
    slow day); in real time, frames arriving meanwhile queued, past four the oldest was
    dropped (by design: the newest wins), and which frames went changed where one camera
    aligned (at quarter rate it passed on good days only). Paced by ~/frames, which answers
    every frame, the node processes all 110 frames on any machine. Session 16 saw 79 poses and
    0.76 m in one of seven runs against `brightvo run`'s 69 poses and 0.33 m; the player then
    waited for the camera's subscriptions only, and the IMU's first 0.5 s lost (by hand) gives
    79 poses and 0.94 m: a later start that this cut aligns worse from (issue 14). Now the
    player waits for every subscription and the node must have had every IMU message
    (session 17: 22 runs, idle, beside three busy processes, stopped at random for 50-400 ms,
    /clock starting 30-200 messages late: all 69 poses, 0.328 m). Session 18: with KLT
    started from the gyro's turn the alignment comes 1.5 s sooner and this cut ends 2.01 m
    off in `brightvo run` as in the node (one camera after a moving start is fragile: README);
    so the node must give `brightvo run`'s poses, the same frames and ATE, and the bar of a
    moving start is only that it did not diverge.
    """
    from brightvo_core.datasets.rosbag import write_from
    from brightvo_core.evaluation.report import evaluate
    from brightvo_core.runner import ground_truth_trajectory

    bag = write_from(ROOT / 'bags' / 'sim_night.mcap', tmp_path / 'cruise.mcap', 9.0)
    reference_ate, truth, config, estimated = reference(bag, 'tracks', True)
    # on /clock: one camera's alignment is the most sensitive to a keyframe without IMU, and
    # on the wall clock a starved machine let 2 images of 110 wait past imu.max_wait_s (0.1 s)
    # for theirs (1.24 m). /clock is no cure alone: rclpy keeps one /clock message (depth 1),
    # so a node behind on its callbacks jumps to the newest time while its IMU still queues;
    # in one full-suite run the ATE then came out 3.29 against 2.01 m. Hence a 1 s wait here.
    node = NodeProcess(domain, {'frontend': 'tracks', 'image_transport': 'raw',
                                'use_sim_time': True, 'imu.max_wait_s': 1.0},
                       params_file=SIM_PARAMS)
    try:
        collector.wait_ready()
        assert_answered(play(domain, bag, *subscribed(raw=True, mono=True), '--exclude', RIGHT,
                             '--raw', '--clock', *PACED), at_most_unanswered=2)
        settle(collector)
        diagnostics = collector.diagnostics
        assert diagnostics.get('camera') == 'monocular', diagnostics
        assert diagnostics.get('pipeline alignments') == '1', sorted(diagnostics.items())
        assert diagnostics.get('frames processed') == diagnostics.get('frames in'), diagnostics
        imu_sent = len(image_stamps(bag, topic='/imu/data'))
        assert diagnostics.get('imu messages in') == str(imu_sent), diagnostics
        assert len(collector.odometry) >= 0.5 * len(image_stamps(bag)), diagnostics
        assert {stamp_ns(m.header.stamp) for m in collector.odometry} == estimated, diagnostics
        ate = evaluate(odometry_trajectory(collector.odometry), ground_truth_trajectory(truth),
                       config.evaluation)['ate_rmse_m']
        # a string, so pytest prints every counter (it shortens a tuple's repr)
        counters = ', '.join(f'{k}: {v}' for k, v in sorted(diagnostics.items()))
        assert 'sync images without IMU (waited too long)' not in diagnostics, counters
        assert ate == pytest.approx(reference_ate, rel=ATE_TOLERANCE), (
            f'{ate:.3f} m against {reference_ate:.3f} m; {counters}')
        assert ate < 5.0, (ate, diagnostics)
    finally:
        assert_clean_stop(node, signal.SIGINT)


def test_bag_replayed_twice_resets_and_goes_on_and_reset_service_restarts(domain, collector):
    """/clock jumps back when the bag loops; ~/reset midway; odometry goes on after both."""
    node = NodeProcess(domain, {'use_sim_time': True}, params_file=SIM_PARAMS)
    try:
        collector.wait_ready()
        player = subprocess.Popen(
            [str(BIN / 'brightvo_play'), str(DAY), '--clock', '--loop', '2', '--duration', '8',
             *subscribed(), *PACED],
            env=ros_env(domain), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        assert collector.wait_for(lambda: len(collector.odometry) >= 30, 120.0)
        answer = collector.call_reset()
        assert answer.success and answer.message == 'estimator reset'
        at_reset = len(collector.odometry)
        assert player.wait(600) == 0
        settle(collector)
    finally:
        assert_clean_stop(node, signal.SIGINT)
    stamps = [stamp_ns(m.header.stamp) for m in collector.odometry]
    jump = next(i for i in range(1, len(stamps)) if stamps[i] < stamps[i - 1])
    first, second = stamps[:jump], stamps[jump:]
    frames = len(image_stamps(DAY, 8.0))
    assert len(first) > at_reset + 20, 'odometry did not go on after ~/reset'
    assert len(second) >= 0.9 * frames and second == sorted(second)
    diagnostics = collector.diagnostics
    assert diagnostics['pipeline reset: ~/reset service'] == '1'
    assert diagnostics['pipeline reset: time went backwards'] == '1'


@pytest.fixture(scope='module')
def imu_400hz_bag(tmp_path_factory):
    from brightvo_core.datasets.simulator.sequence import simulate, SimulationSpec

    out = tmp_path_factory.mktemp('sim400')
    simulate(SimulationSpec('day', 8.0, seed=5, scale=0.2, imu_hz=400.0, compress=True),
             out / 'sim', overwrite=True)
    return out / 'sim' / 'sim.mcap'


def test_400hz_imu_loses_no_message_while_the_network_runs(domain, collector, imu_400hz_bag):
    from brightvo_core.datasets.rosbag import BagReader

    with BagReader(imu_400hz_bag) as bag:
        imu_messages = bag.topics['/imu/data'][1]
    # reliable end to end: best effort may drop in DDS on a saturated machine by design; what
    # is tested is that the node itself (callback, queue, estimator) loses nothing
    node = NodeProcess(domain, {'frontend': 'brightvo',
                                'qos_overrides./imu/data.subscription.reliability': 'reliable'},
                       params_file=SIM_PARAMS)
    try:
        collector.wait_ready()
        # paced: the IMU between two frames still goes out at 400 Hz while the network runs
        assert_answered(play(domain, imu_400hz_bag, *subscribed(mono=True), *PACED),
                        at_most_unanswered=2)
        settle(collector)
        assert collector.wait_for(lambda: collector.diagnostics.get('imu messages in') ==
                                  str(imu_messages), 3.0), collector.diagnostics
    finally:
        assert_clean_stop(node, signal.SIGTERM)
    diagnostics = collector.diagnostics
    assert len(collector.odometry) >= 0.9 * len(image_stamps(imu_400hz_bag)), diagnostics
    lost = {k: v for k, v in diagnostics.items()
            if 'imu' in k and ('drop' in k or 'skipped' in k) and v != '0'}
    assert not lost, lost
    assert int(diagnostics['frames processed']) >= 0.9 * int(diagnostics['images in'])


@pytest.mark.parametrize('override, message', [
    ('imu.gyro_noise_rad_s_sqrthz:=abc', "imu.gyro_noise_rad_s_sqrthz: expected float, got 'abc'"),
    ('imu.gyro_noise_rad_s_sqrthz:=-1.0', 'imu.gyro_noise_rad_s_sqrthz: must be > 0'),
    ('stereo:=3', 'stereo: expected bool, got 3'),
    ('frontend:=nope', "frontend: 'nope' is not one of"),
    ('extrinsics.body_cam_xyz_m:=[1,0,1.65]', 'Sequence should be of same type'),
])
def test_an_invalid_parameter_exits_non_zero_with_one_clear_line(domain, override, message):
    done = subprocess.run([str(BIN / 'vo_node'), '--ros-args', '-p', override],
                          env=ros_env(domain), capture_output=True, text=True, timeout=60)
    lines = [line for line in (done.stdout + done.stderr).splitlines() if line.strip()]
    ours = [line for line in lines if line.startswith('vo_node: ')]
    assert done.returncode == 2
    assert len(ours) == 1 and message in ours[0], lines
    # rcl itself logs one line when it cannot parse the command line; nothing else is said
    assert all(line in ours or '[rcl]' in line for line in lines), lines


def test_an_integer_is_a_valid_float_parameter(domain, collector):
    node = NodeProcess(domain, {'imu.gyro_noise_rad_s_sqrthz': 1, 'tf_timeout_s': 2})
    try:
        collector.wait_ready()
    finally:
        assert_clean_stop(node, signal.SIGINT)


def test_real_euroc_stereo_with_distortion_through_the_node(domain, collector, tmp_path):
    """The real EuRoC snippet: raw distorted images, a pair rectified by its CameraInfos."""
    from brightvo_core import runner
    from brightvo_core.cli import main
    from brightvo_core.config import load_config
    from brightvo_core.frontends import DEFAULT_FRONTEND
    mav0 = ROOT.parent / 'shared' / 'data' / 'euroc_V1_01_micro' / 'mav0'
    if not mav0.is_dir():
        pytest.skip(f'reference data not present: {mav0}')
    bag = tmp_path / 'euroc.mcap'
    assert main(['convert', 'euroc', str(mav0), '--out', str(bag)]) == 0
    params_file = ROOT / 'config' / 'euroc.yaml'
    config = runner.bag_extrinsics(bag, load_config(params_file))
    # the node's default front end, and the same in the reference run
    result = runner.run_pass(bag, config, runner.make_frontend(DEFAULT_FRONTEND, bag, config))
    reference_ate = runner.metrics_against(result.states, result.ground_truth, config,
                                           odom=True)['ate_rmse_m']
    # no tf2_ros here: the extrinsics (cam0's T_BS) come in as parameters
    ext = config.extrinsics
    params = {'image_transport': 'raw', 'extrinsics.body_cam_xyz_m': list(ext.body_cam_xyz_m),
              'extrinsics.body_cam_quat_xyzw': list(ext.body_cam_quat_xyzw),
              # raw 752x480 at 20 Hz from a reliable publisher: a best-effort subscription
              # (the default, REP 2003) lost a third of them in DDS here, and the node says
              # so (stamp gaps); the IMU stays best effort (reliable, it came 100+ ms late)
              **{f'qos_overrides.{topic}.subscription.reliability': 'reliable'
                 for topic in ('/cam0/image_raw', '/cam1/image_raw')}}
    remaps = dict(remappings({'image': '/cam0/image_raw', 'camera_info': '/cam0/camera_info',
                              'right_image': '/cam1/image_raw',
                              'right_camera_info': '/cam1/camera_info', 'imu': '/imu0'}))
    node = NodeProcess(domain, params, params_file=params_file, remaps=remaps)
    try:
        collector.wait_ready()
        # half speed and paced: at 1x, on 2 cores under the whole suite, the stereo front end
        # (40 ms a frame at 20 Hz) had the node drop 3 frames as busy, by design (the newest
        # wins); a slower machine dropped 37 of 95 at half speed
        play(domain, bag, '--wait-for', '/cam0/image_raw', '/cam0/camera_info', '/cam1/image_raw',
             '/cam1/camera_info', '/imu0', '--raw',
             '--qos', 'reliable', '--rate', '0.5', *PACED)
        settle(collector)
        diagnostics = collector.diagnostics
        assert diagnostics.get('camera') == 'stereo', diagnostics
        assert diagnostics['images missing (stamp gaps)'] == '0', diagnostics
        # best effort beside two raw image streams, DDS lost 0.5-2 % of the IMU samples here,
        # 3.2-3.8 % in 3 of 11 runs on session 13's slower machine (and in 1 of 4 before its
        # node change; reliable, they came 100+ ms late and frames queued behind them); the
        # odometry below is held to its bound all the same
        imu_sent = len(image_stamps(bag, topic='/imu0'))
        assert int(diagnostics['imu messages in']) >= 0.95 * imu_sent, diagnostics
        assert 'sync images without IMU (waited too long)' not in diagnostics, str(diagnostics)
        ate = assert_good_odometry(collector.odometry, image_stamps(bag, topic='/cam0/image_raw'),
                                   result.ground_truth, config, reference_ate, 'euroc stereo',
                                   # the run's ATE with 1.5 % of the IMU samples left out
                                   # at random (6 seeds): 7.4-9.5 mm against 7.9 mm with all
                                   diagnostics, abs_tolerance_m=0.004)
        assert ate < 0.02  # the MAV stands: under 2 cm
    finally:
        assert_clean_stop(node, signal.SIGINT)
