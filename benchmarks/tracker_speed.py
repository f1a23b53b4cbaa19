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
Feature tracker cost per frame against the pairwise geometric front end, in one run.

On the real frames in ../shared/data: EuRoC (752x480, mono and stereo) and KITTI 01 (stereo,
1241x376). Each round times the tracker and the pairwise front end on the same frames, in
turn, so machine noise hits both; the medians over rounds and their ratio are printed, with
the tracks' mean age (what the tracker adds: a corner followed over many frames). Run from
the root:

    .venv/bin/python benchmarks/tracker_speed.py [--rounds 3]
"""

import argparse
import itertools
from pathlib import Path
import sys
import time

from brightvo_core.camera import stereo_cameras
from brightvo_core.frontends import build_frontend
from brightvo_core.tracking import FeatureTracker
import numpy as np

DATA = Path(__file__).resolve().parents[1].parent / 'shared' / 'data'


def sequences():
    from brightvo_core.datasets.euroc import EurocSequence
    from brightvo_core.datasets.kitti import KittiSequence

    euroc = DATA / 'euroc_V1_01_micro' / 'mav0'
    kitti = DATA / 'kitti_odometry_head' / 'dataset'
    if euroc.is_dir():
        yield 'EuRoC mono', EurocSequence(euroc), False
        yield 'EuRoC stereo', EurocSequence(euroc), True
    if kitti.is_dir():
        yield 'KITTI 01 stereo', KittiSequence(kitti, '01'), True


def load(sequence, stereo, n):
    frames = []
    for left, right in itertools.islice(sequence.frames(), n):
        frames.append(left.with_right(right.image) if stereo and right is not None else left)
    return frames


def time_tracker(sequence, stereo, frames):
    left, right, _ = stereo_cameras(sequence.intrinsics, sequence.right_intrinsics)
    tracker = FeatureTracker(left, right if stereo else None)
    ms, ages = [], []
    for frame in frames:
        start = time.perf_counter()
        tracked = tracker.track(frame)
        ms.append((time.perf_counter() - start) * 1e3)
        ages.append(tracked.ages.mean())
    return ms, float(np.mean(ages))


def time_pairwise(sequence, stereo, frames):
    frontend = build_frontend('geometric', sequence.intrinsics,
                              sequence.right_intrinsics if stereo else None)
    ms = []
    for previous, current in itertools.pairwise(frames):
        start = time.perf_counter()
        frontend.estimate(previous, current)
        ms.append((time.perf_counter() - start) * 1e3)
    return ms


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--frames', type=int, default=50)
    args = parser.parse_args()
    rows = list(sequences())
    if not rows:
        sys.exit(f'no reference data under {DATA}')
    print(f'{"":18s} {"tracker ms":>11s} {"pairwise ms":>12s} {"ratio":>6s} {"track age":>10s}')
    for name, sequence, stereo in rows:
        frames = load(sequence, stereo, args.frames)
        tracker_ms, pairwise_ms, age = [], [], 0.0
        for r in range(args.rounds):
            print(f'  {name}: round {r + 1}/{args.rounds}', file=sys.stderr, end='\r')
            ms, age = time_tracker(sequence, stereo, frames)
            tracker_ms += ms[1:]  # the first frame only detects
            pairwise_ms += time_pairwise(sequence, stereo, frames)
        t, p = np.median(tracker_ms), np.median(pairwise_ms)
        print(f'{name:18s} {t:11.1f} {p:12.1f} {t / p:6.2f} {age:10.1f}')


if __name__ == '__main__':
    main()
