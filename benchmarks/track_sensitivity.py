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
How one camera + IMU depends on its tracks' errors: the tracker's tracks at their true places.

Runs consistency.py's 60 s drives with `tracks` and one camera, first as they are, then with
the tracker's own tracks (the same corners and lifetimes) moved to where the simulator's true
geometry puts them, plus a fixed offset per track (``--offset``, px) and a little noise per
frame (``--noise``, px: KLT's error on a still image is that small; tenths of a pixel of
white noise per frame would hide every stop from the still detector), and then with those
true tracks drawn back towards where they began by a share of their flow (``--shrinks``):
the drag that KLT shows at night (`benchmarks/track_accuracy.py`). Prints ATE % of the path
and the position NEES per drive and the median / mean / worst per variant; plots the ATE per
drive (OUT/track_sensitivity.png). From the project root:

    .venv/bin/python benchmarks/track_sensitivity.py [--conditions rain] [--seeds 1,2,3,4]
        [--shrinks 0.01,0.03] [--out runs/track_sensitivity]
"""

import argparse
from pathlib import Path
import sys

from brightvo_core.config import load_config
from brightvo_core.datasets.simulator.render import PIXEL_CENTRE
from brightvo_core.datasets.simulator.sequence import frames_with_depth, SimulationSpec
from brightvo_core.evaluation.track_accuracy import place_corner
from brightvo_core.geometry import invert_transform
from brightvo_core.tracking import TrackedFrame
from consistency import drive, run_one  # the sibling benchmark's (this script's folder)
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DURATION_S, SCALE = 60.0, 0.5


class TrueTracks:
    """Stands in for a FeatureTracker: its tracks, each at its true place (the docstring)."""

    def __init__(self, tracker, spec, truth, shrink=0.0, offset_px=0.3, noise_px=0.05):
        """``truth``: ``true_frames(spec)``, rendered once for every variant of a drive."""
        self._tracker = tracker
        self._K = np.asarray(spec.intrinsics.K, float)
        self._K_inv = np.linalg.inv(self._K)
        self._truth = truth
        self._shrink, self._offset_px, self._noise_px = shrink, offset_px, noise_px
        self._rng = np.random.default_rng(spec.seed)
        self._world, self._start, self._offset = {}, {}, {}

    def __getattr__(self, name):  # counters, camera, ...: the tracker's
        return getattr(self._tracker, name)

    def reset(self):
        self._tracker.reset()

    def track(self, frame, R_prev_cur=None):
        tracked = self._tracker.track(frame, R_prev_cur)
        depth, T_world_cam = self._truth[frame.t_ns]
        T_cam_world = invert_transform(T_world_cam)
        keep, points = [], []
        for i, (track_id, point, age) in enumerate(zip(
                tracked.ids.tolist(), tracked.points, tracked.ages.tolist(), strict=True)):
            if age == 0:
                self._begin(track_id, point, depth, T_world_cam)
            if track_id not in self._world:
                continue  # its corner had no one depth (an edge, the sky): left out
            p_cam = T_cam_world[:3, :3] @ self._world[track_id] + T_cam_world[:3, 3]
            if p_cam[2] <= 0.5:
                continue
            true = (self._K @ p_cam)[:2] / p_cam[2] - PIXEL_CENTRE
            true -= self._shrink * (true - self._start[track_id])
            keep.append(i)
            points.append(true + self._offset[track_id]
                          + self._rng.normal(0.0, self._noise_px, 2) * (age > 0))
        keep = np.array(keep, int)
        points = np.array(points, float).reshape(-1, 2)
        # raw = rectified: the simulated drives have no lens distortion
        return TrackedFrame(tracked.t_ns, tracked.ids[keep], points, points,
                            tracked.right_x[keep], tracked.ages[keep], tracked.darkness,
                            tracked.counts)

    def _begin(self, track_id, point, depth, T_world_cam):
        placed = place_corner(point + PIXEL_CENTRE, depth, self._K_inv)
        if placed is None:
            return
        self._world[track_id] = T_world_cam[:3, :3] @ placed + T_world_cam[:3, 3]
        self._start[track_id] = point.copy()
        # KLT's error on a corner is mostly its own, the same frame after frame
        self._offset[track_id] = self._rng.normal(0.0, self._offset_px, 2) \
            if self._offset_px > 0 else np.zeros(2)


def true_frames(spec):
    """Return {stamp: (true depth, T_world_cam)} for every frame of ``spec``'s drive."""
    frames = frames_with_depth(spec, 0, round(spec.duration_s * spec.camera_hz))
    return {frame.t_ns: (depth, T_world_cam) for frame, depth, T_world_cam in frames}


def run(bag, spec, truth, config, variant, args):
    """One drive with ``variant`` ('klt' or a shrink); return (ATE % of the path, NEES)."""
    def true_tracks(frontend):
        frontend.tracker = TrueTracks(frontend.tracker, spec, truth, variant, args.offset,
                                      args.noise)

    _, metrics = run_one(bag, 'tracks', True, config,
                         adapt=None if variant == 'klt' else true_tracks)
    if 'ate_rmse_m' not in metrics:
        return float('nan'), float('nan')
    return (100.0 * metrics['ate_rmse_m'] / metrics['path_length_m'],
            metrics['nees_position_mean'])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--conditions', default='rain')
    parser.add_argument('--seeds', default='1,2,3,4,5,6,7,8')
    parser.add_argument('--shrinks', default='0.01,0.03',
                        help='shares of the flow the true tracks are drawn back by (0: none)')
    parser.add_argument('--offset', type=float, default=0.3, help='px, per track')
    parser.add_argument('--noise', type=float, default=0.05, help='px, per frame')
    parser.add_argument('--config', default=str(ROOT / 'config' / 'sim.yaml'))
    parser.add_argument('--out', type=Path, default=Path('runs/track_sensitivity'))
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(',')]
    variants = ['klt', 0.0] + [float(s) for s in args.shrinks.split(',') if float(s) > 0]
    config = load_config(args.config)
    results = {}
    for condition in args.conditions.split(','):
        for seed in seeds:
            spec = SimulationSpec(condition, DURATION_S, seed, SCALE)
            bag = drive(ROOT / 'runs' / 'nees', condition, DURATION_S, seed, SCALE)
            truth = true_frames(spec)
            for variant in variants:
                ate, nees = run(bag, spec, truth, config, variant, args)
                results.setdefault((condition, label(variant)), []).append(ate)
                print(f'{condition} seed {seed} {label(variant)}: ATE {ate:.3f} %, '
                      f'position NEES {nees:.1f}', file=sys.stderr, flush=True)
    print(f'{"drives":<22} {"median":>7} {"mean":>7} {"worst":>7}  (ATE % of the path)')
    for (condition, name), ates in results.items():
        a = np.array(ates)
        print(f'{condition + ", " + name:<22} {np.nanmedian(a):7.3f} {np.nanmean(a):7.3f} '
              f'{np.nanmax(a):7.3f}')
    args.out.mkdir(parents=True, exist_ok=True)
    plot(results, seeds, args.out / 'track_sensitivity.png')
    print(f'wrote {args.out}/track_sensitivity.png', file=sys.stderr)


def label(variant):
    if variant == 'klt':
        return 'KLT'
    return 'true tracks' if variant == 0.0 else f'true, {100 * variant:g} % drag'


def plot(results, seeds, path):
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    for (condition, name), ates in results.items():
        ax.semilogy(seeds, ates, marker='o', label=f'{condition}, {name}')
    ax.set_xlabel('seed')
    ax.set_ylabel('ATE (% of the path)')
    ax.set_title('one camera + IMU, tracks: KLT against true tracks')
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


if __name__ == '__main__':
    main()
