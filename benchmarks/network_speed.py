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
Network inference per frame pair by model size and input size, in one run (issue 15 part 3).

Every (model, input, mode) predictor is built first; then each round times every one of them in
turn, so the machine's noise hits all alike. Printed: the median and p90 over rounds and the
ratio to the square 224x224 input (196 tokens, where the ViT sizes are usually quoted) of the
same model and mode. At KITTI's aspect (3.3:1) 96x320 has 120 tokens, 80x272 85, 64x192 (the demo
checkpoint's input) 48. Random weights, KITTI-sized frames (`brightvo bench` for one
configuration with the accuracy of each mode against fp32). Run from the root:

    .venv/bin/python benchmarks/network_speed.py [--models small base] [--plot PNG]
"""

import argparse
import sys

from brightvo_core.evaluation.plots import save_png
from brightvo_core.vonet.bench import synthetic_pairs
from brightvo_core.vonet.config import ModelConfig
from brightvo_core.vonet.model import BrightVONet
from brightvo_core.vonet.predictor import MODES, Predictor
import numpy as np
import torch

SQUARE = (224, 224)


def parse_input(text):
    height, _, width = text.partition('x')
    return int(height), int(width)


def build(models, inputs, modes, threads):
    """Return {(model, (h, w), mode): Predictor}, every one warmed up (compiled)."""
    predictors = {}
    for size in models:
        for shape in inputs:
            torch.manual_seed(0)
            net = BrightVONet(ModelConfig(size=size, image_height=shape[0],
                                          image_width=shape[1])).eval()
            for mode in modes:
                print(f'preparing {size} {shape[0]}x{shape[1]} {mode}', file=sys.stderr,
                      flush=True)
                predictors[size, shape, mode] = Predictor(net, mode=mode, threads=threads)
    return predictors


def measure(predictors, rounds, runs):
    """Interleaved rounds: {key: [inference ms, ...]}."""
    pairs = synthetic_pairs(4)
    times = {key: [] for key in predictors}
    for r in range(rounds):
        print(f'round {r + 1}/{rounds}', file=sys.stderr, flush=True)
        for key, predictor in predictors.items():
            for k in range(runs):
                times[key].append(predictor.timed(*pairs[k % len(pairs)])[1] * 1e3)
    return times


def table(times, patch=16):
    lines = [f'{"model":<7}{"input":>9}{"tokens":>8}{"mode":>14}{"median ms":>11}'
             f'{"p90 ms":>8}{"x 224x224":>11}']
    for (size, shape, mode), ms in times.items():
        median = np.median(ms)
        square = times.get((size, SQUARE, mode))
        ratio = f'{median / np.median(square):11.2f}' if square else f'{"-":>11}'
        tokens = (shape[0] // patch) * (shape[1] // patch)
        lines.append(f'{size:<7}{shape[0]:>4}x{shape[1]:<4}{tokens:>8}{mode:>14}{median:>11.1f}'
                     f'{np.percentile(ms, 90):>8.1f}{ratio}')
    return '\n'.join(lines)


def plot(times, path):
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    keys = list(times)
    fig, ax = plt.subplots(figsize=(max(6, 0.5 * len(keys)), 4.5), dpi=110)
    modes = list(dict.fromkeys(mode for _, _, mode in keys))
    bars = ax.bar(range(len(keys)), [np.median(times[k]) for k in keys],
                  color=[f'C{modes.index(mode)}' for _, _, mode in keys])
    ax.set_xticks(range(len(keys)), [f'{s}\n{h}x{w}' for s, (h, w), _ in keys], fontsize=7)
    ax.legend([bars[[k[2] for k in keys].index(mode)] for mode in modes], modes)
    ax.set_ylabel('median ms per frame pair (batch 1)')
    ax.set_title('BrightVO inference on this machine, by model, input and mode')
    ax.grid(True, axis='y', lw=0.3)
    fig.tight_layout()
    save_png(fig, path)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--models', nargs='+', default=['small', 'base'])
    parser.add_argument('--inputs', nargs='+', type=parse_input,
                        default=[SQUARE, (96, 320), (80, 272), (64, 192)], help='HEIGHTxWIDTH ...')
    parser.add_argument('--modes', nargs='+', choices=MODES, default=['compile-bf16', 'int8'])
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--runs', type=int, default=10, help='timed pairs per round')
    parser.add_argument('--threads', type=int, default=2)
    parser.add_argument('--plot', help='write a bar chart of the medians here (PNG)')
    args = parser.parse_args()
    times = measure(build(args.models, args.inputs, args.modes, args.threads), args.rounds,
                    args.runs)
    print(f'torch {torch.__version__}, {args.threads} threads, {args.rounds} rounds x '
          f'{args.runs} pairs')
    print(table(times))
    if args.plot:
        plot(times, args.plot)


if __name__ == '__main__':
    main()
