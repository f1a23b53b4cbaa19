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
``brightvo run``: stream a bag through the VioPipeline and write every result a user wants.

Outputs in the run folder: ``odometry.mcap`` (nav_msgs/Odometry per frame, the final
nav_msgs/Path, the input's /tf_static), ``trajectory.tum`` / ``trajectory.kitti`` (+ times),
``odometry.tum`` (the continuous odom pose), ``metrics.json`` (against the bag's ground truth
when it has one, for the fused run and for the comparison modes), ``timing.json`` and
``trajectory.png``. Every file is written atomically; an interrupted run still writes what it
has.
"""

import dataclasses
import functools
import json
import logging
import resource
import time

from brightvo_core.datasets.rosbag import BagReader, BagWriter
from brightvo_core.errors import BrightVOError, EvaluationError
from brightvo_core.evaluation.consistency import nees
from brightvo_core.evaluation.report import evaluate
from brightvo_core.evaluation.trajectory import (
    camera_trajectory,
    Trajectory,
    write_kitti,
    write_tum,
)
from brightvo_core.fileio import write_text_atomic
from brightvo_core.frontends import (
    build_frontend,
    FRONTENDS,
    GEOMETRIC_FRONTENDS,
    NETWORK_FRONTENDS,
)
from brightvo_core.frontends.stereo import StereoPairing
from brightvo_core.geometry import quat_xyzw_from_rotation
from brightvo_core.pipeline import VioPipeline
from brightvo_core.sync import GNSS, IMAGE, IMU, SensorSync
from brightvo_core.types import CameraIntrinsics, GnssFix, ImageFrame, ImuSample, OdometrySample
import numpy as np

LOG = logging.getLogger(__name__)


@dataclasses.dataclass
class RunResult:
    """What one pass over a bag produced."""

    mode: str
    states: list
    ground_truth: list
    counters: dict
    timings: dict
    frames_per_s: float
    interrupted: bool = False
    frontend: str = ''  # the one that ran: 'tracks', 'stereo', 'geometric' (monocular), ...
    # each stage's recent durations in ms, in order (the last 10,000: see StageTimings)
    stage_ms: dict = dataclasses.field(default_factory=dict)
    stereo: bool = False  # whether it read the right camera


def bag_extrinsics(path, config):
    """
    Return the config with T_body_cam / T_body_imu from the bag's /tf_static when it has them.

    The camera and IMU frames are those named by the first image and IMU messages.
    """
    topics = config.topics
    with BagReader(path, on_error='skip') as bag:
        available = bag.topics
        if topics.tf_static not in available:
            LOG.info('extrinsics: %s has no %s, using the configured ones', path,
                     topics.tf_static)
            return config
        statics = _static_transforms(bag, topics.tf_static)
        frames = _sensor_frames(bag, config)
    base = config.frames.base_frame
    ext = config.extrinsics
    changes = {}
    for key, frame in frames.items():
        T = statics.get((base, frame))
        if T is None:
            LOG.info('extrinsics: no %s -> %s in %s, using the configured %s', base, frame,
                     topics.tf_static, key)
            continue
        q = quat_xyzw_from_rotation(T[:3, :3])
        changes[f'body_{key}_xyz_m'] = tuple(float(v) for v in T[:3, 3])
        changes[f'body_{key}_quat_xyzw'] = tuple(float(v) for v in q)
        LOG.info('extrinsics: %s -> %s from %s', base, frame, topics.tf_static)
    return dataclasses.replace(config, extrinsics=dataclasses.replace(ext, **changes))


def _sensor_frames(bag, config):
    frames = {}
    wanted = [t for t in (config.topics.image, config.topics.image + '/compressed',
                          config.topics.imu) if t in bag.topics]
    for message in bag.messages(wanted):
        key = 'imu' if isinstance(message.value, ImuSample) else 'cam'
        frames.setdefault(key, message.value.frame_id)
        if len(frames) == 2 or len(frames) == len(wanted):
            break
    return frames


def camera_intrinsics(path, topic, required=True):
    """Read the first CameraInfo on a topic (the classical front ends need the matrix)."""
    with BagReader(path, on_error='skip') as bag:
        if topic not in bag.topics:
            if not required:
                return None
            raise BrightVOError(f'{path}: no {topic} (CameraInfo) topic; the geometric front '
                                'end needs the intrinsics (the bag has '
                                f'{", ".join(sorted(bag.topics)) or "no topics"})')
        for message in bag.messages([topic]):
            if isinstance(message.value, CameraIntrinsics):
                return message.value
    if required:
        raise BrightVOError(f'{path}: no valid CameraInfo message on {topic}')
    return None


@functools.lru_cache(maxsize=2)
def _network_frontend(network_config, checkpoint):
    # one network for the fused and VO-only passes: loading (and compiling) it once; it keeps
    # no state between pairs but the preprocessed previous frame, keyed by its stamp
    from brightvo_core.frontends.network import load_network_frontend

    frontend = load_network_frontend(network_config, checkpoint)
    LOG.info('front end: BrightVO network (%s, %s)', checkpoint or network_config.checkpoint
             or 'demo checkpoint', network_config.mode)
    return frontend


def make_frontend(name, path, config, checkpoint=None, mono=False):
    """
    Build the configured front end, or fail with a clear error when none is usable.

    ``geometric`` is stereo (metric) when the bag has a right camera that rectifies with the
    left one (a baseline in its CameraInfo, or both cameras on /tf_static) and ``mono`` is off,
    monocular (translation direction only, scaled by the IMU) otherwise. Both front ends see
    undistorted cameras (the network: remapped images) where the CameraInfo has a distortion.
    """
    if name not in FRONTENDS:
        raise BrightVOError(f'unknown front end {name!r} (one of {", ".join(FRONTENDS)})')
    topics = config.topics
    geometric = name in GEOMETRIC_FRONTENDS
    left = camera_intrinsics(path, topics.camera_info, required=geometric)
    right = (None if mono or not geometric else
             camera_intrinsics(path, topics.right_camera_info, required=False))
    T_left_right = (camera_extrinsics(path, topics.tf_static, left.frame_id, right.frame_id)
                    if right is not None and right.baseline_m <= 0 else None)
    network = _network_frontend(config.network, checkpoint) if name in NETWORK_FRONTENDS else None
    return build_frontend(name, left, right, T_left_right, network)


def camera_extrinsics(path, tf_topic, left_frame, right_frame):
    """T_left_right from the bag's static transforms of both cameras, or None without them."""
    with BagReader(path, on_error='skip') as bag:
        statics = _static_transforms(bag, tf_topic)
    for (parent, child), T_parent_right in statics.items():
        T_parent_left = statics.get((parent, left_frame))
        if child == right_frame and T_parent_left is not None:
            return np.linalg.inv(T_parent_left) @ T_parent_right
    return None


def _static_transforms(bag, topic):
    """{(parent, child): T_parent_child} of every transform on the topic (none: empty)."""
    statics = {}
    if topic in bag.topics:
        for message in bag.messages([topic]):
            statics.update({(t.parent_frame, t.child_frame): t.T_parent_child
                            for t in message.value})
    return statics


def run_pass(path, config, frontend, progress=None):
    """Stream the bag once through a pipeline; returns a RunResult."""
    topics = config.topics
    pipeline = VioPipeline(config, frontend)
    states, truth = [], []
    interrupted = False
    start = time.perf_counter()
    with BagReader(path, on_error='skip') as bag:
        available = bag.topics
        image_topic = _image_topic(topics.image, available)
        if image_topic is None:
            raise BrightVOError(f'{path}: no image topic {topics.image} (or /compressed); '
                                f'it has {", ".join(sorted(available))}')
        right_topic = (_image_topic(topics.right_image, available)
                       if getattr(frontend, 'stereo', False) else None)
        wanted = [t for t in (image_topic, right_topic, topics.imu, topics.gnss,
                              topics.ground_truth) if t in available]
        pairs = StereoPairing(right_topic is not None)
        # the one ingest path (the node's too): arrival = the bag's log time
        sync = SensorSync(config.imu, imu_expected=pipeline.uses_imu and topics.imu in available)
        try:
            for i, message in enumerate(bag.messages(wanted)):
                value, arrival_ns = message.value, message.log_t_ns
                released = []
                if isinstance(value, ImuSample):
                    released = sync.add(IMU, value, arrival_ns)
                elif isinstance(value, ImageFrame):
                    for frame in pairs.add(value, message.topic == right_topic):
                        released += sync.add(IMAGE, frame, arrival_ns)
                elif isinstance(value, OdometrySample):
                    truth.append(value)
                elif isinstance(value, GnssFix):
                    released = sync.add(GNSS, value, arrival_ns)
                states += deliver(pipeline, released)
                if progress:
                    progress(i + 1)
            states += deliver(pipeline, sync.flush())
        except KeyboardInterrupt:
            interrupted = True
            LOG.warning('interrupted: writing what was estimated so far')
        skipped = bag.stats.skipped
    elapsed = time.perf_counter() - start
    counters = dict(pipeline.counters)
    counters.update({f'imu {k}': v for k, v in pipeline.imu.counts.items()})
    counters.update({f'sync {k}': v for k, v in sync.counters.items()})
    counters.update(pipeline.gnss.counters)
    counters.update({f'frontend {k}': v for k, v in getattr(frontend, 'counters', {}).items()})
    counters['bad messages skipped'] = skipped
    timings = pipeline.timings
    return RunResult(config.backend.mode, states, truth, counters, timings.summary(),
                     counters.get('frames', 0) / max(elapsed, 1e-9), interrupted,
                     getattr(frontend, 'name', ''),
                     {stage: timings.values(stage) for stage in timings.summary()},
                     right_topic is not None)


def deliver(pipeline, released):
    """Hand SensorSync releases to the pipeline in order; returns the images' estimates."""
    states = []
    for kind, value in released:
        if kind == IMU:
            pipeline.add_imu(value)
        elif kind == GNSS:
            pipeline.add_gnss(value)
        else:
            states += pipeline.add_image(value)
    return states


def message_total(path, config):
    """How many messages a pass reads (what a progress bar counts to)."""
    t = config.topics
    with BagReader(path) as bag:
        return bag.message_count([name for name in (
            t.image, t.image + '/compressed', t.right_image, t.right_image + '/compressed',
            t.imu, t.gnss, t.ground_truth) if name in bag.topics])


def _image_topic(base, available):
    return next((t for t in (base, base + '/compressed') if t in available), None)


def trajectory_of(states, odom=False):
    stamps = [s.t_ns for s in states]
    poses = [s.T_odom_body if odom else s.T_world_body for s in states]
    return Trajectory(np.stack(poses), stamps) if states else None


def ground_truth_trajectory(samples):
    if not samples:
        return None
    samples = sorted({s.t_ns: s for s in samples}.values(), key=lambda s: s.t_ns)
    return Trajectory(np.stack([s.T_world_body for s in samples]), [s.t_ns for s in samples])


def metrics_against(states, truth, config, odom=False):
    est, ref = trajectory_of(states, odom), ground_truth_trajectory(truth)
    if est is None or ref is None or len(est) < 3:
        return None
    try:
        summary = evaluate(est, ref, config.evaluation)
        # the published covariance against the errors it should describe
        covariances = [s.odom_covariance_ros if odom else s.pose_covariance_ros
                       for s in states]
        summary.update(nees(est, covariances, ref, round(
            config.evaluation.max_time_difference_s * 1e9)).summary())
        return summary
    except EvaluationError as err:
        return {'error': str(err)}


def write_outputs(result, config, out_dir, bag_path):
    """Write the fused run's files into out_dir (atomically, one by one)."""
    states = result.states
    out_dir.mkdir(parents=True, exist_ok=True)
    if states:
        write_tum(trajectory_of(states), out_dir / 'trajectory.tum')
        # KITTI's devkit compares camera-0 poses relative to the first frame
        write_kitti(camera_trajectory(trajectory_of(states), config.extrinsics.T_body_cam),
                    out_dir / 'trajectory.kitti', out_dir / 'trajectory.times')
        write_tum(trajectory_of(states, odom=True), out_dir / 'odometry.tum')
    _write_bag(states, config, out_dir / 'odometry.mcap', bag_path)


def _write_bag(states, config, path, bag_path):
    frames, topics = config.frames, config.topics
    statics = []
    with BagReader(bag_path, on_error='skip') as bag:
        if topics.tf_static in bag.topics:
            statics = list(bag.messages([topics.tf_static]))
    with BagWriter(path, overwrite=True) as out:
        enc = out.encoder
        for message in statics:
            out.write(topics.tf_static, message.log_t_ns, enc.tf(message.value))
        for state in states:
            odometry = enc.odometry(state, frames.odom_frame, frames.base_frame)
            out.write(topics.odom, state.t_ns, odometry)
        if states:
            poses = [(s.t_ns, s.T_odom_body) for s in states]
            out.write(topics.path, states[-1].t_ns, enc.path(states[-1].t_ns, poses,
                                                             frames.odom_frame))


def peak_rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def summarise(fused, comparisons, config, frontend_name):
    """metrics.json and timing.json contents."""
    metrics = {'frontend': frontend_name, 'frontend_in_use': fused.frontend,
               'stereo': fused.stereo,
               'alignment': config.evaluation.alignment,
               'ground_truth': bool(fused.ground_truth), 'frames': len(fused.states),
               'interrupted': fused.interrupted, 'counters': fused.counters}
    fused_metrics = metrics_against(fused.states, fused.ground_truth, config)
    metrics['fused'] = fused_metrics
    metrics['fused_odom'] = metrics_against(fused.states, fused.ground_truth, config, odom=True)
    for mode, other in comparisons.items():
        metrics[f'{mode}_only'] = (other if isinstance(other, dict) else
                                   metrics_against(other.states, other.ground_truth, config))
    ratios = {}
    for mode in comparisons:
        other = metrics.get(f'{mode}_only') or {}
        if fused_metrics and 'ate_rmse_m' in fused_metrics and 'ate_rmse_m' in other:
            ratios[f'ate_{mode}_only_over_fused'] = other['ate_rmse_m'] / max(
                fused_metrics['ate_rmse_m'], 1e-12)
    metrics['ratios'] = ratios
    timing = {'stages': fused.timings, 'frames_per_s': fused.frames_per_s,
              'peak_rss_mb': peak_rss_mb()}
    return metrics, timing


def write_json(path, payload):
    def clean(value):
        if isinstance(value, float) and not np.isfinite(value):
            return None
        if isinstance(value, dict):
            return {k: clean(v) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [clean(v) for v in value]
        if isinstance(value, np.generic):
            return clean(value.item())
        return value

    write_text_atomic(path, json.dumps(clean(payload), indent=2, sort_keys=True) + '\n')


def aligned_track(result, self_reference=False):
    """
    Return (estimate SE(3)-aligned to the ground truth, matched ground truth, position errors).

    None when the run has under 3 estimates, or no ground truth (unless ``self_reference``:
    then the estimate is its own reference, for a plot of a bag without ground truth).
    """
    from brightvo_core.evaluation.alignment import align
    from brightvo_core.evaluation.association import associate

    est, ref = trajectory_of(result.states), ground_truth_trajectory(result.ground_truth)
    if est is None or len(est) < 3 or (ref is None and not self_reference):
        return None
    est_m, ref_m = associate(est, est if ref is None else ref, 10_000_000)
    aligned, _, _ = align(est_m, ref_m, 'se3')
    return aligned, ref_m, np.linalg.norm(aligned.positions - ref_m.positions, axis=1)


def plot_run(fused, path, title):
    """Top view of the estimate (aligned) against the ground truth."""
    from brightvo_core.evaluation.plots import plot_top_view

    track = aligned_track(fused, self_reference=True)
    if track is None:
        return False
    plot_top_view(*track, path, title)
    return True
