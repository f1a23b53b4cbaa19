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
The feature tracker's error against the simulator's true geometry, per KLT window and image.

Renders a stretch of a simulated drive with its true depth (the frames `brightvo simulate`
writes for the same condition and seed), tracks it with each KLT window on each contrast
stretch (TrackerConfig.enhancement), and prints per track age the median error, the share
beyond 2 px, the share that kept less than half of its true flow ("short": KLT held it near
where it was), the median share of its true flow kept ("kept") and the median error along
the ray from the image centre (negative: tracks that lag behind looming texture, which one
camera reads as a slower car). Plots the radial error over age per variant
(OUT/track_accuracy.png). The default stretch is seed 8's day drive at 9.5 m/s, where one
camera + IMU lost a quarter of its scale with 21 px windows.
From the project root:

    .venv/bin/python benchmarks/track_accuracy.py [--seed 8] [--condition day]
        [--frames 160:230] [--windows 21,15] [--enhancements clahe,normalised]
        [--out runs/track_accuracy]
"""

import argparse
from pathlib import Path
import sys

from brightvo_core.camera import Camera
from brightvo_core.datasets.simulator.render import PIXEL_CENTRE
from brightvo_core.datasets.simulator.sequence import frames_with_depth, SimulationSpec
from brightvo_core.evaluation.track_accuracy import track_errors
from brightvo_core.fileio import write_text_atomic
from brightvo_core.tracking import ENHANCEMENTS, FeatureTracker, TrackerConfig
import numpy as np

_MIN_PER_AGE = 30  # observations of an age to plot its median


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--seed', type=int, default=8)
    parser.add_argument('--condition', default='day')
    parser.add_argument('--duration', type=float, default=60.0,
                        help="the drive simulated (s): 60 is consistency.py's drives")
    parser.add_argument('--frames', default='160:230', help='first:end frame (10 Hz)')
    parser.add_argument('--windows', default='21,15', help='KLT windows (px) to compare')
    parser.add_argument('--enhancements', default='clahe,normalised',
                        help=f'contrast stretches to compare, of {",".join(ENHANCEMENTS)}')
    parser.add_argument('--out', type=Path, default=Path('runs/track_accuracy'))
    args = parser.parse_args()
    first, end = (int(v) for v in args.frames.split(':'))
    spec = SimulationSpec(args.condition, args.duration, args.seed, 0.5)
    if not 0 <= first < end <= args.duration * spec.camera_hz:
        parser.error(f'--frames {args.frames}: not within the {args.duration:g} s drive')
    print(f'rendering frames {first}-{end - 1} of the {args.condition} drive, seed {args.seed}',
          file=sys.stderr)
    frames = list(frames_with_depth(spec, first, end - first))
    enhancements = args.enhancements.split(',')
    if not set(enhancements) <= set(ENHANCEMENTS):
        parser.error(f'--enhancements {args.enhancements}: of {",".join(ENHANCEMENTS)}')
    results = {}
    for window in (int(w) for w in args.windows.split(',')):
        for enhancement in enhancements:
            config = TrackerConfig(lk_window_px=window, enhancement=enhancement)
            tracker = FeatureTracker(Camera(spec.intrinsics), config=config)
            errors = track_errors(tracker, frames, spec.intrinsics.K, PIXEL_CENTRE)
            label = f'{window} px, {enhancement}'
            results[label] = errors
            print(f'\nKLT window {label} ({len(errors.ages)} observations)')
            print(f'{"ages":>7} {"n":>6} {"median":>8} {"> 2 px":>7} {"short":>7} '
                  f'{"kept":>6} {"radial":>8}')
            for row in errors.summary():
                print(f'{row["ages"]:>7} {row["n"]:6d} {row["median_px"]:7.2f}  '
                      f'{row["over_2px"]:6.3f}  {row["short"]:6.3f} {row["kept_median"]:6.3f} '
                      f'{row["radial_median_px"]:+8.3f}')
    args.out.mkdir(parents=True, exist_ok=True)
    plot(results, args.out / 'track_accuracy.png',
         f'{args.condition} drive, seed {args.seed}, frames {first}-{end - 1}')
    write_text_atomic(args.out / 'track_accuracy.txt', ''.join(
        f'{label.replace(" ", "")} {r["ages"]} {r["n"]} {r["median_px"]:.3f} '
        f'{r["over_2px"]:.3f} {r["short"]:.3f} {r["kept_median"]:.3f} '
        f'{r["radial_median_px"]:.3f}\n'
        for label, e in results.items() for r in e.summary()))
    print(f'\nwrote {args.out}/track_accuracy.png', file=sys.stderr)


def plot(results, path, title):
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for label, errors in results.items():
        # ages that enough tracks reach: the oldest few tracks' median is noise
        ages = [a for a in range(1, 31) if np.sum(errors.ages == a) >= _MIN_PER_AGE]
        medians = [np.median(errors.radial_px[errors.ages == a]) for a in ages]
        ax.plot(ages, medians, marker='o', ms=3, label=label)
    ax.axhline(0.0, color='k', lw=0.8)
    ax.set_xlabel('track age (frames)')
    ax.set_ylabel('median radial error (px)')
    ax.set_title(title)
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


if __name__ == '__main__':
    main()
