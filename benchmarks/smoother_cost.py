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

Simulates a long car drive (default 1000 s: 10,000 keyframes at 10 Hz, 200 Hz IMU) with the
ground-truth-plus-noise front end of the tests, runs the fused pipeline, and prints the
smoother's update time (median, p90, p99) over the first and the last 1,000 keyframes, their
ratio, and the peak RSS at a quarter, half and all of the run. Run from the project root:

    .venv/bin/python benchmarks/smoother_cost.py [--duration 1000]
"""

import argparse
from pathlib import Path
import resource
import sys
import time

from brightvo_core.config import BrightVOConfig
from brightvo_core.pipeline import VioPipeline
from brightvo_core.types import ImuSample
import numpy as np


def main():
    # the ground-truth front end is a test helper: for tests and benchmarks, never the CLI
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))
    from simulated_drive import make_drive, NoisyTruthFrontend

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--duration', type=float, default=1000.0)
    args = parser.parse_args()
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
    update = np.array(pipeline.smoother.update_ms)
    first, last = update[1:1001], update[-1000:]
    for name, part in (('first 1000', first), ('last 1000', last), ('all', update)):
        print(f'{name:>10}: median {np.median(part):.2f} ms, p90 {np.percentile(part, 90):.2f}'
              f' ms, p99 {np.percentile(part, 99):.2f} ms')
    print(f'ratio last/first median: {np.median(last) / np.median(first):.3f}')
    print('peak RSS at 1/4, 1/2, 3/4, 1: ' + ', '.join(f'{r:.0f} MB' for r in rss))
    print(f'resets: {pipeline.counters["resets"]}, recoveries: {pipeline.smoother.recoveries}')


if __name__ == '__main__':
    main()
