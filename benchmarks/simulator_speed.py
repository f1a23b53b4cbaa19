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
Rendering speed of the simulator at KITTI size (1241 x 376), per lighting condition.

Prints, per condition, the median and p90 time to render one image (one thread) over 30
frames of a drive and the frame rate it gives (goal: at least 10 frames/s on 2 cores), then
the frame rate of the whole ``simulate`` job (stereo pairs rendered on two threads, PNGs and
the bag written) over a short drive. Run from the project root:

    .venv/bin/python benchmarks/simulator_speed.py [--scale 1.0] [--frames 30] [--seconds 5]
"""

import argparse
from pathlib import Path
import tempfile
import time

from brightvo_core.datasets.simulator.motion import car_drive
from brightvo_core.datasets.simulator.render import CONDITIONS, Renderer
from brightvo_core.datasets.simulator.sequence import simulate, SimulationSpec, T_BODY_CAM
from brightvo_core.datasets.simulator.world import build_world
import numpy as np


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--scale', type=float, default=1.0)
    parser.add_argument('--frames', type=int, default=30)
    parser.add_argument('--seconds', type=float, default=5.0,
                        help='drive length for the whole-job rate (0: skip it)')
    args = parser.parse_args()
    motion = car_drive(60.0, seed=1)
    start = time.perf_counter()
    world = build_world(motion, seed=1)
    print(f'world built in {time.perf_counter() - start:.2f} s')
    intrinsics = SimulationSpec(scale=args.scale).intrinsics
    times = np.linspace(5.0, 55.0, args.frames)
    samples = motion.sample(times)
    for name, lighting in CONDITIONS.items():
        renderer = Renderer(world, intrinsics, lighting, seed=0)
        ms = []
        for T, v in zip(samples.T_world_body, samples.velocity_world_m_s, strict=True):
            t0 = time.perf_counter()
            renderer.render(T @ T_BODY_CAM, T, float(np.linalg.norm(v)))
            ms.append((time.perf_counter() - t0) * 1e3)
        print(f'{name:>9} {intrinsics.width}x{intrinsics.height}: median {np.median(ms):6.1f} '
              f'ms, p90 {np.percentile(ms, 90):6.1f} ms -> {1e3 / np.median(ms):5.1f} frames/s')
    if args.seconds > 0:
        whole_job(args.scale, args.seconds)


def whole_job(scale, seconds):
    """Frames per second of `brightvo simulate` (stereo, written out) per condition."""
    for name in CONDITIONS:
        spec = SimulationSpec(name, duration_s=seconds, seed=1, scale=scale)
        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            summary = simulate(spec, Path(tmp) / 'out')
            elapsed = time.perf_counter() - start
        print(f'{name:>9} simulate {seconds:g} s, stereo: {summary["frames"] / elapsed:5.1f} '
              f'frames/s ({2 * summary["frames"] / elapsed:5.1f} images/s) in {elapsed:.1f} s')


if __name__ == '__main__':
    main()
