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
Validation figures of a network checkpoint, one row per held-out KITTI-layout sequence.

The network's relative poses are chained without IMU or smoother (what the front end alone
is worth): loss, KITTI t_rel / r_rel, ATE (SE(3)-aligned) and the NEES of the motion over
20-pair runs with the checkpoint's calibrated variances (6 when they fit) per sequence.
``--baseline`` scores a second checkpoint on the same sequences in the same run (with the
ratio of t_rel), and ``--plot`` draws each sequence's chained paths over the truth. Run
from the root:

    .venv/bin/python benchmarks/network_validation.py CHECKPOINT ROOT:SEQ [ROOT:SEQ ...] \
        [--baseline OTHER] [--plot runs/network_validation.png]
"""

import argparse
import functools

from brightvo_core.evaluation.plots import save_png, top_view_axes
from brightvo_core.vonet.checkpoint import load_checkpoint
from brightvo_core.vonet.data import SequencePairs
from brightvo_core.vonet.training import sequence_figures


@functools.cache  # a baseline of the same input size scores the frames already loaded
def load(spec, height, width):
    return SequencePairs.load(spec, height, width)


def score(path, specs):
    """Each sequence's figures for checkpoint ``path``, printed as a table as they come."""
    model, config, info = load_checkpoint(path)
    print(f'{path}: {config.size} / {config.fusion}, {config.image_height}x'
          f'{config.image_width}, epoch {info.get("epoch", "?")}')
    print(f'{"sequence":<44} {"loss":>7} {"t_rel %":>8} {"r_rel":>8} {"ATE m":>7} '
          f'{"NEES":>7}')
    figures = []
    for spec in specs:
        seq = load(spec, config.image_height, config.image_width)
        f = dict(sequence_figures(model, seq), truth=seq.poses)
        print(f'{spec:<44} {f["loss"]:7.3f} {f["t_rel_pct"]:8.2f} '
              f'{f["r_rel_deg_per_100m"]:8.2f} {f["ate_m"]:7.2f} {f["nees"]:7.2f}', flush=True)
        figures.append(f)
    return figures


def plot(specs, runs, path):
    """One panel per sequence: the true path and each checkpoint's chained one (unaligned)."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(specs), figsize=(4 * len(specs), 4.2), dpi=100,
                             squeeze=False)
    for k, (spec, ax) in enumerate(zip(specs, axes[0], strict=True)):
        truth = runs[0][1][k]['truth'][:, :3, 3]
        a, b = top_view_axes(truth)
        ax.plot(truth[:, a], truth[:, b], 'k--', lw=1.2, label='truth')
        for name, figures in runs:
            chained = figures[k]['poses'][:, :3, 3]
            ax.plot(chained[:, a], chained[:, b], lw=1.0,
                    label=f'{name}: t_rel {figures[k]["t_rel_pct"]:.1f} %')
        ax.set_title(spec.rstrip('/').split('/')[-1].removesuffix(':00'), fontsize=9)
        ax.set_aspect('equal', adjustable='datalim')
        ax.grid(True, lw=0.3)
        ax.legend(fontsize=7, loc='best')
    fig.suptitle('network alone, relative poses chained from the first true pose (m)')
    fig.tight_layout()
    save_png(fig, path)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('checkpoint')
    parser.add_argument('sequences', nargs='+', metavar='ROOT:SEQ')
    parser.add_argument('--baseline', help='a second checkpoint to score beside it')
    parser.add_argument('--plot', help='PNG of the chained paths over the truth')
    args = parser.parse_args()
    runs = [('checkpoint', score(args.checkpoint, args.sequences))]
    if args.baseline:
        runs.append(('baseline', score(args.baseline, args.sequences)))
        print(f'{"sequence":<44} {"t_rel ratio (checkpoint / baseline)":>36}')
        for spec, new, old in zip(args.sequences, runs[0][1], runs[1][1], strict=True):
            print(f'{spec:<44} {new["t_rel_pct"] / old["t_rel_pct"]:36.2f}')
    if args.plot:
        plot(args.sequences, runs, args.plot)
        print(f'plot: {args.plot}')


if __name__ == '__main__':
    main()
