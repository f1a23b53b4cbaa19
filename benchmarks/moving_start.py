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
Starts while driving: each bag cut at several offsets, run with `tracks` + IMU.

`--frontend hybrid` runs the tracks with the network instead (its speed needs no alignment).

Per (bag, offset, cameras) it prints the published odometry's ATE (SE(3) aligned, m and %
of the path), how long after the cut the first estimate came, the first speed against the
truth's, and with one camera the visual-inertial alignment's tries and their median time;
`--compare` reruns one camera with the alignment off (backend.vi_align_max_wait_s 0: the
start before it). Plots ATE against the offset (OUT/moving_start.png); `--trace` also plots
each run's speed against the truth's, its tilt error and IMU biases over time
(OUT/trace_*.png: where a start that began well went wrong). From the root:

    .venv/bin/python benchmarks/moving_start.py [--bags bags/sim_day.mcap ...]
        [--offsets 0,3,6,9,12] [--compare] [--trace] [--out runs/moving_start]
"""

import argparse
import dataclasses
import json
from pathlib import Path
import tempfile

from brightvo_core import runner
from brightvo_core.config import load_config
from brightvo_core.datasets.rosbag import write_from
import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def run_one(bag, mono, config, frontend='tracks', trace=None):
    """Return the run's figures (a row); ``trace``: a path for plot_trace's figure."""
    config = runner.bag_extrinsics(bag, config)
    result = runner.run_pass(bag, config,
                             runner.make_frontend(frontend, bag, config, mono=mono))
    if trace is not None:
        plot_trace(result, trace)
    odom = runner.metrics_against(result.states, result.ground_truth, config, odom=True) or {}
    truth = {s.t_ns: s for s in result.ground_truth}
    row = {'ate_m': odom.get('ate_rmse_m', float('nan')),
           'ate_pct': 100 * odom.get('ate_rmse_m', float('nan')) / max(
               odom.get('path_length_m', float('nan')), 1e-9),
           'estimates': len(result.states),
           'alignment_tries': result.timings.get('alignment', {}).get('n', 0),
           'alignment_median_ms': result.timings.get('alignment', {}).get('median_ms', 0.0)}
    if result.states:
        first = result.states[0]
        row['first_after_s'] = (first.t_ns - result.ground_truth[0].t_ns) * 1e-9
        row['first_speed_m_s'] = float(np.linalg.norm(first.velocity_world_m_s))
        if first.t_ns in truth:
            row['true_speed_m_s'] = float(np.linalg.norm(truth[first.t_ns].velocity_world_m_s))
    return row


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--bags', nargs='+', default=[str(ROOT / 'bags' / 'sim_day.mcap'),
                                                      str(ROOT / 'bags' / 'sim_night.mcap')])
    parser.add_argument('--offsets', default='0,3,6,9,12')
    parser.add_argument('--config', default=str(ROOT / 'config' / 'sim.yaml'))
    parser.add_argument('--frontend', default='tracks', choices=('tracks', 'hybrid'),
                        help='hybrid: the network gives the speed, no alignment needed')
    parser.add_argument('--compare', action='store_true',
                        help='also one camera with the alignment off')
    parser.add_argument('--trace', action='store_true',
                        help='plot the speed, tilt error and IMU biases of each run over time')
    parser.add_argument('--out', default=str(ROOT / 'runs' / 'moving_start'))
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    config = load_config(args.config)
    off = dataclasses.replace(config, backend=dataclasses.replace(config.backend,
                                                                  vi_align_max_wait_s=0.0))
    variants = [('stereo', False, config), ('mono', True, config)]
    if args.compare:
        variants.append(('mono, no alignment', True, off))
    offsets = [float(x) for x in args.offsets.split(',')]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for bag, name_of_bag in zip(args.bags, bag_names(args.bags), strict=True):
            for offset in offsets:
                cut = write_from(bag, Path(tmp) / f'{name_of_bag}_{offset:g}.mcap', offset)
                for name, mono, cfg in variants:
                    label = name.split(',')[0] + ('_off' if cfg is off else '')
                    trace = (out / f'trace_{name_of_bag}_{offset:g}_{label}.png'
                             if args.trace else None)
                    row = {'bag': name_of_bag, 'offset_s': offset, 'cameras': name,
                           **run_one(cut, mono, cfg, args.frontend, trace)}
                    rows.append(row)
                    print(f"{row['bag']:>16} +{offset:4.1f} s {name:>18}: ATE "
                          f"{row['ate_m']:7.3f} m ({row['ate_pct']:5.2f} %), first after "
                          f"{row.get('first_after_s', float('nan')):4.1f} s at "
                          f"{row.get('first_speed_m_s', float('nan')):5.2f} m/s (true "
                          f"{row.get('true_speed_m_s', float('nan')):5.2f}), alignment "
                          f"tries {row['alignment_tries']} of median "
                          f"{row['alignment_median_ms']:.0f} ms", flush=True)
    (out / 'moving_start.json').write_text(json.dumps(rows, indent=1))
    plot(rows, out / 'moving_start.png', args.frontend)
    print(f'wrote {out / "moving_start.json"} and {out / "moving_start.png"}')


def bag_names(bags):
    """Return a name per bag: its stem, or its folders too where stems repeat (sim.mcap)."""
    stems = [Path(b).stem for b in bags]
    return [stem if stems.count(stem) == 1 else '_'.join(Path(b).with_suffix('').parts[-3:])
            for b, stem in zip(bags, stems, strict=True)]


def plot(rows, path, frontend):
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for key in sorted({(r['bag'], r['cameras']) for r in rows}):
        mine = [r for r in rows if (r['bag'], r['cameras']) == key]
        ax.plot([r['offset_s'] for r in mine], [r['ate_m'] for r in mine], 'o-',
                label=f'{key[0]} {key[1]}')
    ax.set_yscale('log')
    ax.set_xlabel('start, s into the drive')
    ax.set_ylabel('odometry ATE, m')
    ax.set_title(f'Starting while driving ({frontend} + IMU)')
    ax.legend(fontsize=7)
    ax.grid(True, which='both', alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_trace(result, path):
    """Speed, tilt error and IMU biases of one run against time since the cut."""
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    truth = {s.t_ns: s for s in result.ground_truth}
    t0 = result.ground_truth[0].t_ns
    states = [s for s in result.states if s.t_ns in truth]
    t_s = [(s.t_ns - t0) * 1e-9 for s in states]
    fig, axes = plt.subplots(4, 1, figsize=(7, 8), sharex=True)
    axes[0].plot(t_s, [np.linalg.norm(s.velocity_world_m_s) for s in states], label='estimate')
    axes[0].plot(t_s, [np.linalg.norm(truth[s.t_ns].velocity_world_m_s) for s in states], 'k--',
                 label='truth')
    axes[0].set_ylabel('speed, m/s')
    axes[0].legend(fontsize=7)
    # both frames are gravity-aligned: the angle between their "up" in the body is the tilt
    # error, whatever the yaw (a steady acceleration taken for a tilt shows here)
    axes[1].plot(t_s, [np.degrees(np.arccos(np.clip(
        s.T_world_body[2, :3] @ truth[s.t_ns].T_world_body[2, :3], -1.0, 1.0)))
        for s in states])
    axes[1].set_ylabel('tilt error, deg')
    for ax, field, unit in ((axes[2], 'gyro_bias_rad_s', 'rad/s'),
                            (axes[3], 'accel_bias_m_s2', 'm/s^2')):
        bias = np.array([getattr(s, field) for s in states]).reshape(-1, 3)
        for axis, name in enumerate('xyz'):
            ax.plot(t_s, bias[:, axis], label=name)
        ax.set_ylabel(f'{field.split("_")[0]} bias, {unit}')
        ax.legend(fontsize=7)
    axes[-1].set_xlabel('s after the cut')
    for ax in axes:
        ax.grid(True, alpha=0.3)
    fig.suptitle(path.stem)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


if __name__ == '__main__':
    main()
