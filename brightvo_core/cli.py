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
The ``brightvo`` command: work on bags and trajectories without ROS.

Subcommands register themselves in ``COMMANDS``; each gets its own argparse parser. One handler
at the top turns a BrightVOError into a single clear line and exit status 2.
"""

import argparse
import dataclasses
import json
import logging
import math
import os
import sys

from brightvo_core import __version__
from brightvo_core.errors import BrightVOError
import numpy as np

LOG = logging.getLogger('brightvo')
EXIT_USER_ERROR = 2


def _json_safe(value):
    """JSON has no NaN: undefined figures become null."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _detect_format(path):
    from brightvo_core.evaluation.trajectory import data_lines

    for _, fields in data_lines(path):
        return 'tum' if len(fields) == 8 else 'kitti'
    return 'kitti'


def _read(path, fmt, times):
    from brightvo_core.evaluation.trajectory import read_kitti, read_tum

    fmt = _detect_format(path) if fmt == 'auto' else fmt
    if fmt == 'tum':
        if times:
            raise BrightVOError(f'{times}: a times file only goes with a KITTI pose file')
        return read_tum(path)
    return read_kitti(path, times)


def cmd_evaluate(args):
    from brightvo_core.config import EvaluationConfig
    from brightvo_core.evaluation.report import evaluate, format_table

    config = EvaluationConfig(alignment=args.align, rpe_delta=args.rpe_delta,
                              rpe_unit=args.rpe_unit, max_time_difference_s=args.max_dt)
    config.validate()
    est = _read(args.est, args.format, args.est_times)
    ref = _read(args.gt, args.format, args.gt_times)
    summary = evaluate(est, ref, config)
    if args.plot:
        _plot(est, ref, config, args)
    if args.json:
        print(json.dumps({k: _json_safe(v) for k, v in summary.items()}, sort_keys=True))
    else:
        print(f'{args.est} vs {args.gt}')
        print(format_table(summary))
        if args.plot:
            print(f'plot: {args.plot}')
    return 0


def _plot(est, ref, config, args):
    from brightvo_core.evaluation.association import associate
    from brightvo_core.evaluation.metrics import AbsoluteTrajectoryError
    from brightvo_core.evaluation.plots import plot_top_view

    est_m, ref_m = associate(est, ref, round(config.max_time_difference_s * 1e9))
    ate = AbsoluteTrajectoryError(config.alignment).compute(est_m, ref_m)
    aligned = est_m.transformed(np.array(ate.details['T_ref_est']), scale=ate.details['scale'])
    plot_top_view(aligned, ref_m, ate.errors, args.plot,
                  f'ATE RMSE {ate.stats.rmse:.3f} m ({config.alignment} alignment)')


def add_evaluate(sub):
    p = sub.add_parser('evaluate', help='compare an estimated trajectory with ground truth',
                       description='ATE, RPE and KITTI t_rel / r_rel of an estimate against '
                                   'a reference trajectory (KITTI or TUM files).')
    p.add_argument('--est', required=True, help='estimated trajectory file')
    p.add_argument('--gt', required=True, help='reference (ground truth) trajectory file')
    p.add_argument('--format', choices=('auto', 'kitti', 'tum'), default='auto',
                   help='file format of both files (default: detected from the columns)')
    p.add_argument('--est-times', help='KITTI times file for --est (one stamp per pose)')
    p.add_argument('--gt-times', help='KITTI times file for --gt')
    p.add_argument('--align', choices=('se3', 'sim3', 'none'), default='se3',
                   help='alignment before ATE (default se3; sim3 for monocular scale)')
    p.add_argument('--rpe-delta', type=float, default=1.0, help='RPE pair spacing (default 1)')
    p.add_argument('--rpe-unit', choices=('frames', 'm'), default='frames',
                   help='unit of --rpe-delta (default frames)')
    p.add_argument('--max-dt', type=float, default=0.01,
                   help='largest stamp difference (s) when associating by time (default 0.01)')
    p.add_argument('--plot', help='write a top-view PNG of both trajectories here')
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.set_defaults(func=cmd_evaluate)


def cmd_info(args):
    from brightvo_core.datasets.rosbag import BagReader

    with BagReader(args.bag) as bag:
        topics = bag.topics
        print(f'{args.bag}: {sum(c for _, c in topics.values())} messages, '
              f'{bag.duration_ns / 1e9:.2f} s')
        width = max((len(t) for t in topics), default=0)
        for topic, (msgtype, count) in sorted(topics.items()):
            print(f'  {topic:<{width}}  {count:>7}  {msgtype}')
    return 0


def add_info(sub):
    p = sub.add_parser('info', help='list the topics of a ROS 2 bag',
                       description='Topics, types and message counts of a bag (.mcap, .db3 '
                                   'or a rosbag2 directory).')
    p.add_argument('bag')
    p.set_defaults(func=cmd_info)


def _floats(n):
    """Return an argparse type that reads n comma-separated numbers."""
    def parse(text):
        try:
            values = tuple(float(v) for v in text.split(','))
        except ValueError:
            values = ()
        if len(values) != n:
            raise argparse.ArgumentTypeError(f'expected {n} comma-separated numbers, got '
                                             f'{text!r}')
        return values
    return parse


def cmd_simulate(args):
    from brightvo_core.datasets.simulator.sequence import simulate, SimulationSpec
    from tqdm import tqdm

    spec = SimulationSpec(args.condition, args.duration, args.seed, args.scale,
                          imu_hz=args.imu_hz, compress=args.compress,
                          gnss_hz=args.gnss_hz, imu_offset_ms=args.imu_offset_ms,
                          imu_jitter_ms=args.imu_jitter_ms, stereo=not args.mono,
                          distortion=tuple(args.distortion or ()), drop_fraction=args.drop,
                          reorder_ms=args.reorder_ms, depth=args.depth).validate()
    total = int(spec.duration_s * spec.camera_hz)
    with tqdm(total=total, unit='frame', desc=f'simulate {spec.condition}') as bar:
        summary = simulate(spec, args.out, progress=lambda n: bar.update(n - bar.n),
                           overwrite=args.overwrite)
    print(f'{args.out}: {summary["frames"]} frames {summary["width"]}x{summary["height"]}, '
          f'{summary["imu_samples"]} IMU samples, bag {args.out}/sim.mcap')
    return 0


def add_simulate(sub):
    from brightvo_core.datasets.simulator.render import CONDITIONS
    from brightvo_core.datasets.simulator.sequence import SimulationSpec

    p = sub.add_parser('simulate', help='generate a low-light street sequence with IMU',
                       description='A KiC4R-like sequence without CARLA: rendered frames, '
                                   'IMU, ground truth, KITTI layout and a ROS 2 bag.')
    p.add_argument('--condition', choices=tuple(CONDITIONS), default='day')
    p.add_argument('--duration', type=float, default=60.0, help='seconds (default 60)')
    p.add_argument('--seed', type=int, default=1, help='drive, world and noise seed')
    p.add_argument('--scale', type=float, default=1.0,
                   help='image size relative to KITTI 1241x376 (default 1)')
    p.add_argument('--compress', action='store_true', help='PNG CompressedImage in the bag')
    p.add_argument('--imu-hz', type=float, default=SimulationSpec.imu_hz,
                   help=f'IMU rate (default {SimulationSpec.imu_hz:.0f} Hz)')
    p.add_argument('--imu-offset-ms', type=float, default=0.0,
                   help='IMU stamps on their own clock: IMU minus camera stamp (fault)')
    p.add_argument('--imu-jitter-ms', type=float, default=0.0,
                   help='uniform jitter of each IMU stamp, below half a sample (fault)')
    p.add_argument('--distortion', type=_floats(4), metavar='K1,K2,P1,P2',
                   help='render through this plumb_bob lens (fault; in CameraInfo and calib)')
    p.add_argument('--drop', type=float, default=0.0, metavar='FRACTION',
                   help='lose this fraction of image and IMU messages in the bag (fault)')
    p.add_argument('--reorder-ms', type=float, default=0.0, metavar='MS',
                   help='messages arrive up to MS late, out of stamp order (fault)')
    p.add_argument('--mono', action='store_true', help='the left camera only')
    p.add_argument('--depth', action='store_true',
                   help='also write the true depth of the left camera (depth_0/, uint16 m x 256; '
                        'training targets)')
    p.add_argument('--gnss-hz', type=float, default=0.0,
                   help='also write NavSatFix at this rate (0.5 m noise; default off)')
    p.add_argument('--out', required=True, help='output folder')
    p.add_argument('--overwrite', action='store_true', help='replace an existing output')
    p.set_defaults(func=cmd_simulate)


def cmd_run(args):
    import dataclasses
    from pathlib import Path

    from brightvo_core import runner
    from brightvo_core.config import BrightVOConfig, load_config
    from tqdm import tqdm

    config = load_config(args.config) if args.config else BrightVOConfig().validate()
    config = runner.bag_extrinsics(args.bag, config)
    out = Path(args.out or Path('runs') / Path(args.bag).stem)
    total = runner.message_total(args.bag, config)

    def one_pass(mode, label):
        cfg = dataclasses.replace(config, backend=dataclasses.replace(config.backend, mode=mode))
        frontend = None if mode == 'imu' else runner.make_frontend(
            args.frontend, args.bag, cfg, args.checkpoint, args.mono)
        with tqdm(total=total, unit='msg', desc=label) as bar:
            return runner.run_pass(args.bag, cfg, frontend, lambda n: bar.update(n - bar.n))

    fused = one_pass('fused', f'run {args.frontend} + IMU')
    comparisons = {}
    has_imu = fused.counters.get('imu received', 0) > 0
    if not has_imu:
        print(f'{args.bag}: no IMU samples on {config.topics.imu}: camera only (VO chaining)')
    if not args.no_compare and not fused.interrupted and has_imu:
        comparisons['imu'] = one_pass('imu', 'compare: IMU only')
        metric = getattr(runner.make_frontend(args.frontend, args.bag, config, args.checkpoint,
                                              args.mono), 'metric', True)
        comparisons['vo'] = (one_pass('vo', 'compare: VO only') if metric else
                             {'error': f'the {args.frontend} front end has no metric scale '
                                       'without IMU'})
    runner.write_outputs(fused, config, out, args.bag)
    metrics, timing = runner.summarise(fused, comparisons, config, args.frontend)
    runner.write_json(out / 'metrics.json', metrics)
    runner.write_json(out / 'timing.json', timing)
    plotted = runner.plot_run(fused, out / 'trajectory.png', f'{Path(args.bag).name}: '
                              f'{args.frontend} + IMU')
    _print_run_summary(args, out, fused, metrics, timing, plotted)
    return 0


def _print_run_summary(args, out, fused, metrics, timing, plotted):
    print(f'{args.bag}: {len(fused.states)} estimates at {timing["frames_per_s"]:.1f} frames/s'
          f'{" (interrupted)" if fused.interrupted else ""}')
    for key in ('fused', 'fused_odom', 'vo_only', 'imu_only'):
        m = metrics.get(key)
        if m and 'ate_rmse_m' in m:
            t_rel = m.get('kitti_t_rel_pct')
            t_rel = 'n/a' if t_rel is None or t_rel != t_rel else f'{t_rel:.2f} %'
            print(f'  {key:<11} ATE {m["ate_rmse_m"]:8.3f} m   t_rel {t_rel}')
        elif m:
            print(f'  {key:<11} {m.get("error", "no figures")}')
    print(f'results in {out}/ (trajectory.tum, odometry.mcap, metrics.json, timing.json'
          f'{", trajectory.png" if plotted else ""})')


def add_run(sub):
    from brightvo_core.frontends import DEFAULT_FRONTEND, FRONTENDS

    p = sub.add_parser('run', help='estimate odometry over a ROS 2 bag',
                       description='Stream a bag (camera + IMU) through the pipeline; write '
                                   'the trajectory, an odometry bag, metrics and timings.')
    p.add_argument('bag', help='.mcap / .db3 file or rosbag2 folder')
    p.add_argument('--config', help='parameter YAML (e.g. config/sim.yaml)')
    p.add_argument('--frontend', choices=FRONTENDS, default=DEFAULT_FRONTEND,
                   help=f'front end (default {DEFAULT_FRONTEND})')
    p.add_argument('--checkpoint', help='network checkpoint for --frontend brightvo or hybrid '
                   '(default: network.checkpoint, else the shipped demo checkpoint)')
    p.add_argument('--out', help='output folder (default runs/<bag name>)')
    p.add_argument('--no-compare', action='store_true',
                   help='skip the VO-only and IMU-only comparison passes')
    p.add_argument('--mono', action='store_true',
                   help='ignore a right camera: the classical front ends go monocular')
    p.set_defaults(func=cmd_run)


def cmd_convert(args):
    from brightvo_core.datasets.convert import convert_sequence
    from brightvo_core.datasets.kitti import KittiSequence
    from tqdm import tqdm

    topics = None
    if args.dataset == 'kitti':
        sequence = KittiSequence(args.odometry, args.sequence, args.camera)
        if args.raw:
            from brightvo_core.datasets.kitti_raw import KittiOdometryWithRaw

            sequence = KittiOdometryWithRaw(sequence, args.raw)
    elif args.dataset == 'euroc':
        import dataclasses

        from brightvo_core.config import TopicsConfig
        from brightvo_core.datasets.euroc import EurocSequence, TOPICS

        sequence = EurocSequence(args.mav0)
        topics = dataclasses.replace(TopicsConfig(), **TOPICS)
    else:
        sequence = KittiSequence(args.root, args.sequence, 0)
    with tqdm(total=len(sequence), unit='frame', desc=f'convert {args.dataset}') as bar:
        counts = convert_sequence(sequence, args.out, topics, compress=args.compress,
                                  overwrite=args.overwrite,
                                  progress=lambda n: bar.update(n - bar.n))
    print(f'{args.out}: ' + ', '.join(f'{topic} {n}' for topic, n in sorted(counts.items())))
    return 0


def add_convert(sub):
    p = sub.add_parser('convert', help='convert a dataset sequence to a ROS 2 bag',
                       description='KITTI odometry, KiC4R (KITTI layout + imu.txt) or EuRoC '
                                   '(ASL mav0) to a ROS 2 bag (.mcap, .db3 or a folder).')
    kinds = p.add_subparsers(dest='dataset', required=True, metavar='DATASET')
    kitti = kinds.add_parser('kitti', help='KITTI odometry layout')
    kitti.add_argument('--odometry', required=True, help='root holding sequences/ and poses/')
    kitti.add_argument('--sequence', required=True, help='sequence id, e.g. 06')
    kitti.add_argument('--camera', type=int, choices=(0, 2), default=0,
                       help='left camera: 0 (grey, with 1 as its stereo partner) or 2 (colour)')
    kitti.add_argument('--raw', help='KITTI raw drive folder (DATE/DATE_drive_NNNN_sync, or '
                       '_extract for the 100 Hz OXTS): IMU, NavSatFix, T_cam_imu')
    kic4r = kinds.add_parser('kic4r', help='KiC4R layout (KITTI + imu.txt), also simulator '
                                           'output')
    kic4r.add_argument('root', help='root holding sequences/ and poses/')
    kic4r.add_argument('--sequence', default='00')
    euroc = kinds.add_parser('euroc', help='EuRoC MAV / ASL layout (cam0 + imu0)')
    euroc.add_argument('mav0', help='the mav0 folder of a sequence')
    for q in (kitti, kic4r, euroc):
        q.add_argument('--out', required=True, help='OUT.mcap, OUT.db3 or a folder')
        q.add_argument('--compress', action='store_true', help='PNG CompressedImage')
        q.add_argument('--overwrite', action='store_true', help='replace an existing output')
        q.set_defaults(func=cmd_convert)


def cmd_bench(args):
    from brightvo_core.vonet.bench import bench, format_table

    result = bench(args.model, args.fusion, args.modes, runs=args.runs, threads=args.threads,
                   height=args.height, width=args.width)
    if args.json:
        print(json.dumps(result, indent=2, default=_json_safe))
    else:
        print(format_table(result))
    return 0


def add_bench(sub):
    from brightvo_core.vonet.config import FUSIONS, SIZES
    from brightvo_core.vonet.predictor import MODES

    p = sub.add_parser('bench', help='time network inference in every precision mode',
                       description='Preprocessing and inference of one frame pair (batch 1, '
                                   'random weights) per mode, against fp32 in the same run.')
    p.add_argument('--model', choices=tuple(SIZES), default='base')
    p.add_argument('--fusion', choices=FUSIONS, default='early')
    p.add_argument('--modes', nargs='+', choices=MODES, default=list(MODES))
    p.add_argument('--runs', type=int, default=50, help='timed runs per mode (default 50)')
    p.add_argument('--threads', type=int, default=2, help='torch threads (default 2)')
    p.add_argument('--height', type=int, default=224)
    p.add_argument('--width', type=int, default=224)
    p.add_argument('--json', action='store_true', help='print one JSON object')
    p.set_defaults(func=cmd_bench)


def cmd_train(args):
    from brightvo_core.vonet.training import train, TrainConfig

    model = _train_model_config(args)
    config = TrainConfig(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr,
                         augment=args.augment, max_steps_per_epoch=args.max_steps_per_epoch,
                         nll_beta=args.nll_beta, flow_weight=args.flow_weight,
                         turn_weight=args.turn_weight, seed=args.seed, workers=args.workers)
    best = train(model, args.train, args.val or [], args.out, config, pretrained=args.pretrained,
                 resume=args.resume, device=args.device, init=args.init)
    if os.environ.get('RANK', '0') == '0':  # under torchrun, the other ranks hold no result
        print(f'{args.out}: best validation loss {best:.4f} (best.safetensors, metrics.csv)')
    return 0


def _train_model_config(args):
    """Return the architecture to train: the options given, or with --init the checkpoint's."""
    from brightvo_core.vonet.checkpoint import read_metadata
    from brightvo_core.vonet.config import ModelConfig

    given = {'size': args.model, 'fusion': args.fusion, 'image_height': args.height,
             'image_width': args.width}
    if not args.init:  # ModelConfig's defaults for the options left out
        return ModelConfig(**{k: v for k, v in given.items() if v is not None})
    config = ModelConfig.from_json(read_metadata(args.init)['config'])
    for key in ('size', 'fusion'):
        if given[key] is not None and given[key] != getattr(config, key):
            raise BrightVOError(f'--init {args.init}: its {key} is {getattr(config, key)}, '
                                f'not {given[key]}; leave --model / --fusion out to fine-tune '
                                'it')
    # the input size may change: the checkpoint's position embeddings are resampled
    return dataclasses.replace(config, **{k: given[k] for k in ('image_height', 'image_width')
                                          if given[k] is not None})


def add_train(sub):
    from brightvo_core.vonet.config import FUSIONS, SIZES
    from brightvo_core.vonet.training import TrainConfig

    d = TrainConfig()
    p = sub.add_parser('train', help='train the network on KITTI-layout sequences',
                       description='Train BrightVO on sequences given as ROOT:SEQ (KITTI '
                                   'odometry, KiC4R, simulator output). Validation is by whole '
                                   'sequence. Under torchrun it trains with DDP.')
    p.add_argument('--train', nargs='+', required=True, metavar='ROOT:SEQ',
                   help='training sequences; one given N times is drawn N times as often')
    p.add_argument('--val', nargs='*', metavar='ROOT:SEQ', help='held-out sequences')
    p.add_argument('--out', required=True, help='run folder (last.pt, best.safetensors, '
                                                'last.safetensors, metrics.csv)')
    # the model options default to None so that --init can tell given from defaulted
    p.add_argument('--model', choices=tuple(SIZES), help='default tiny')
    p.add_argument('--fusion', choices=FUSIONS, help='default early')
    p.add_argument('--height', type=int, help='input height (multiple of 16; default 224)')
    p.add_argument('--width', type=int, help='input width (multiple of 16; default 224)')
    p.add_argument('--pretrained', help='local ViT weights (timm/DeiT or Hugging Face layout)')
    p.add_argument('--init', metavar='CHECKPOINT',
                   help='start from this brightvo checkpoint (fine-tuning; the model options '
                        'are its own, but --height / --width may change the input size: its '
                        'position embeddings are resampled)')
    p.add_argument('--epochs', type=int, default=d.epochs)
    p.add_argument('--batch-size', type=int, default=d.batch_size)
    p.add_argument('--lr', type=float, default=d.lr)
    p.add_argument('--nll-beta', type=float, default=d.nll_beta,
                   help='beta-NLL weight exponent (0: plain Gaussian NLL)')
    p.add_argument('--flow-weight', type=float, default=d.flow_weight,
                   help='weight of the auxiliary optical-flow loss on sequences with true '
                        'depth (depth_0/, `simulate --depth`); 0: poses only')
    p.add_argument('--turn-weight', type=float, default=d.turn_weight,
                   help='draw pairs that turn more than 1 deg a frame this many times as '
                        'often (1: uniform)')
    p.add_argument('--augment', type=float, default=d.augment,
                   help='probability of the low-light augmentation per pair')
    p.add_argument('--max-steps-per-epoch', type=int, default=0, help='0: the whole set')
    p.add_argument('--workers', type=int, default=0, help='data loader processes')
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--device', help='cpu, cuda, cuda:1 (default: cuda when present)')
    p.add_argument('--resume', action='store_true', help='continue OUT/last.pt')
    p.set_defaults(func=cmd_train)


def cmd_calibrate(args):
    from brightvo_core.vonet.training import calibrate_checkpoint, TrainConfig
    import torch

    config = TrainConfig(calibration_window=args.window)
    figures = calibrate_checkpoint(args.checkpoint, args.val, args.out, config,
                                   torch.float16 if args.fp16 else torch.float32)
    print(f'{"sequence":<40} {"t_rel %":>8} {"r_rel":>8} {"NEES before":>12}')
    for spec, f in zip(args.val, figures, strict=True):
        print(f'{spec:<40} {f["t_rel_pct"]:8.2f} {f["r_rel_deg_per_100m"]:8.2f} '
              f'{f["nees"]:12.2f}')
    print(f'{args.out}: variances calibrated over runs of {args.window} pairs (NEES now 6 '
          'on these sequences)')
    return 0


def add_calibrate(sub):
    from brightvo_core.vonet.training import TrainConfig

    p = sub.add_parser('calibrate', help="fit a checkpoint's variances on held-out sequences",
                       description='Scale the predicted variances of a network checkpoint so '
                                   'that, on held-out sequences, the error of the motion '
                                   'summed over --window consecutive pairs matches them (NEES '
                                   '6), and write the result as a new checkpoint.')
    p.add_argument('checkpoint')
    p.add_argument('--val', nargs='+', required=True, metavar='ROOT:SEQ',
                   help='held-out sequences (not trained on)')
    p.add_argument('--out', required=True, help='calibrated checkpoint (.safetensors)')
    p.add_argument('--window', type=int, default=TrainConfig.calibration_window,
                   help='pairs per run (default: the smoother lag at 10 Hz)')
    p.add_argument('--fp16', action='store_true', help='store weights in float16 (half size)')
    p.set_defaults(func=cmd_calibrate)


def cmd_evaluate_suite(args):
    from brightvo_core.evaluation.suite import load_suite, run_suite

    suite = load_suite(args.suite)
    rows = run_suite(suite, args.out)
    failed = sum(1 for r in rows if r.get('error'))
    print(f'{args.out}/report.md: {len(rows)} runs, {failed} failed '
          '(report.html, results.json, trajectories.png, error_vs_distance.png)')
    return 0


def add_evaluate_suite(sub):
    p = sub.add_parser('evaluate-suite', help='run sequences x configurations into one report',
                       description='Run every sequence of a suite file in every configuration '
                                   '(front end, IMU, GNSS, checkpoint) and write tables and '
                                   "plots like the paper's. See suites/*.yaml.")
    p.add_argument('suite', help='suite YAML (e.g. suites/sim_conditions.yaml)')
    p.add_argument('--out', required=True, help='report folder (data/ and runs/ inside)')
    p.set_defaults(func=cmd_evaluate_suite)


COMMANDS = (add_evaluate, add_evaluate_suite, add_info, add_simulate, add_run, add_convert,
            add_bench, add_train, add_calibrate)


def build_parser():
    parser = argparse.ArgumentParser(
        prog='brightvo', description='BrightVO visual-inertial odometry, without ROS.')
    parser.add_argument('--version', action='version', version=f'brightvo {__version__}')
    parser.add_argument('-v', '--verbose', action='store_true', help='log debug messages')
    sub = parser.add_subparsers(dest='command', required=True, metavar='COMMAND')
    for add in COMMANDS:
        add(sub)
    return parser


def main(argv=None):
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format='%(levelname)s %(name)s: %(message)s')
    logging.getLogger('matplotlib').setLevel(logging.WARNING)
    try:
        return args.func(args)
    except BrightVOError as err:
        print(f'brightvo {args.command}: error: {err}', file=sys.stderr)
        return EXIT_USER_ERROR
    except KeyboardInterrupt:
        print(f'brightvo {args.command}: interrupted', file=sys.stderr)
        return 130


if __name__ == '__main__':
    sys.exit(main())
