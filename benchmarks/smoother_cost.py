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
Cost of the back end over a long drive, and whether it stays flat in sequence length.

Without ``--bag``: simulates a long car drive (default 1000 s: 10,000 keyframes at 10 Hz,
200 Hz IMU) with the ground-truth-plus-noise front end of the tests, runs the fused
pipeline, and prints the smoother's update time (median, p90, p99) over the first and the
last 1,000 keyframes, their ratio, and the peak RSS at a quarter, half and all of the run.

With ``--bag`` (a long drive from ``brightvo simulate --duration 1000``): runs it as
``brightvo run`` does with ``--frontend`` (default tracks), and prints the same for each
frame's whole cost (front end included) over its first and last 1,000 frames, and for the
smoother's updates over its first and last 1,000 keyframes. Both print the pauses of Python's
garbage collector from start-up on (a suspect for the p99; session 30, the 60 s day drive
with --bag: 74 young-generation collections, 17 ms in all, none over 1.7 ms, and one full
collection of 16 ms; counted from after the imports, the run itself had 37 young ones, 9 ms
in all, and no full one: not the p99's cause). Run from the project root:

    .venv/bin/python benchmarks/smoother_cost.py [--duration 1000]
    .venv/bin/python benchmarks/smoother_cost.py --bag runs/long_day/sim.mcap [--mono]
"""

import argparse
import gc
from pathlib import Path
import resource
import sys
import time

from brightvo_core.config import BrightVOConfig
from brightvo_core.pipeline import VioPipeline
from brightvo_core.types import ImuSample
import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main():
    # the ground-truth front end is a test helper: for tests and benchmarks, never the CLI
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--duration', type=float, default=1000.0)
    parser.add_argument('--bag', help='a long simulated drive: its real front end instead')
    parser.add_argument('--frontend', default='tracks')
    parser.add_argument('--mono', action='store_true')
    parser.add_argument('--config', default=str(ROOT / 'config' / 'sim.yaml'))
    args = parser.parse_args()
    pauses = collector_pauses()
    try:
        if args.bag:
            return over_bag(args)
        return over_drive(args)
    finally:
        report_pauses(pauses)


def collector_pauses():
    """Record each garbage collection's pause (ms) by generation, from now on."""
    pauses, started = {0: [], 1: [], 2: []}, [0.0]

    def callback(phase, info):
        if phase == 'start':
            started[0] = time.perf_counter()
        else:
            pauses[info['generation']].append((time.perf_counter() - started[0]) * 1e3)

    gc.callbacks.append(callback)
    return pauses


def report_pauses(pauses):
    for generation, values in pauses.items():
        if values:
            print(f'garbage collector, generation {generation}: {len(values)} collections, '
                  f'longest {max(values):.2f} ms, {sum(values):.0f} ms in all')


def over_drive(args):
    """Run the ground-truth-plus-noise front end over a simulated drive of ``args.duration``."""
    from simulated_drive import make_drive, NoisyTruthFrontend

    config = BrightVOConfig()
    start = time.perf_counter()
    drive = make_drive(config, args.duration, seed=11)
    print(f'simulated {args.duration:.0f} s in {time.perf_counter() - start:.1f} s: '
          f'{len(drive.frame_t_ns)} frames, {len(drive.imu)} IMU samples')
    pipeline = VioPipeline(config, NoisyTruthFrontend(drive.truth, config.extrinsics.T_body_cam))
    events = drive.events()
    rss, frames = [], 0
    start = time.perf_counter()
    for item in events:
        if isinstance(item, ImuSample):
            pipeline.add_imu(item)
            continue
        pipeline.add_image(item)
        frames += 1
        if frames % (len(drive.frame_t_ns) // 4) == 0:
            rss.append(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
            print(f'  {frames} frames, {time.perf_counter() - start:.0f} s', flush=True)
    report('smoother update', pipeline.timings.values('isam2 update')[1:])
    print('peak RSS at 1/4, 1/2, 3/4, 1: ' + ', '.join(f'{r:.0f} MB' for r in rss))
    print(f'resets: {pipeline.counters["resets"]}, recoveries: {pipeline.smoother.recoveries}')


def report(what, values):
    """Print median / p90 / p99 of the first and last 1,000 values, and the medians' ratio."""
    values = np.asarray(values, float)
    first, last = values[:1000], values[-1000:]
    print(f'{what} ({len(values)} in all):')
    for name, part in (('first 1000', first), ('last 1000', last), ('all', values)):
        print(f'  {name:>10}: median {np.median(part):.2f} ms, p90 '
              f'{np.percentile(part, 90):.2f} ms, p99 {np.percentile(part, 99):.2f} ms')
    print(f'  ratio last/first median: {np.median(last) / np.median(first):.3f}')


def over_bag(args):
    from brightvo_core import runner
    from brightvo_core.config import load_config
    from tqdm import tqdm

    config = runner.bag_extrinsics(args.bag, load_config(args.config))
    frontend = runner.make_frontend(args.frontend, args.bag, config, mono=args.mono)
    start = time.perf_counter()
    with tqdm(total=runner.message_total(args.bag, config), unit='msg',
              desc=f'{args.frontend} over {Path(args.bag).name}') as bar:
        result = runner.run_pass(args.bag, config, frontend,
                                 progress=lambda n: bar.update(n - bar.n))
    print(f'{args.bag}: {result.counters.get("frames", 0)} frames in '
          f'{time.perf_counter() - start:.0f} s, {args.frontend}'
          f'{" mono" if args.mono else ""}')
    # StageTimings keeps the last 10,000 of each stage: a longer bag loses its first ones
    report('whole frame', result.stage_ms['frame'][1:])
    report('smoother, per keyframe', result.stage_ms['smoother'])
    report('ISAM2 update alone, per keyframe', result.stage_ms['isam2 update'])
    for part in ('landmarks', 'read back'):  # the smoother stage's Python beside the update
        if result.stage_ms.get(part):
            report(f'{part}, per keyframe', result.stage_ms[part])
    odom = runner.metrics_against(result.states, result.ground_truth, config, odom=True) or {}
    print(f'peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB; '
          f'odometry ATE {odom.get("ate_rmse_m", float("nan")):.2f} m over '
          f'{odom.get("path_length_m", float("nan")):.0f} m; resets '
          f'{result.counters.get("resets", 0)}')
    for name, count in sorted(result.counters.items()):
        if name.startswith('reset: ') or 'without' in name:
            print(f'  {name}: {count}')


if __name__ == '__main__':
    main()
