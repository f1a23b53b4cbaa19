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
Consistency of the published odometry: position and yaw NEES on simulated drives.

For each condition and seed a drive is simulated (kept in OUT/<condition>/ for seed 1,
OUT/seed<N>/<condition>/ for the others, for the next run) and run with each front end,
stereo + IMU and mono + IMU, as `brightvo run` does. Prints ATE (SE(3) aligned, m and % of
the path) and the mean NEES of the published odometry (`fused_odom`) against ground truth
aligned at the first pose (goal: between 1 and 9, a consistent estimator gives 3 for position
and 1 for yaw), and plots each run's position error with its 3-sigma bound
(OUT/[seed<N>_]<condition>_<front end>_<cameras>.png). With several seeds it also prints the
median and worst ATE and the mean NEES of each row over them and plots every run's ATE
(OUT/ate_over_seeds.png); the rows go to OUT/consistency.json.

A single run's ATE moves a lot for small changes of the method (README: a 1 % change of one
threshold moved two-camera drives by -15 to +41 %, one camera's by up to 8x): compare
methods over several seeds. From the project root:

    .venv/bin/python benchmarks/consistency.py [--conditions day,dusk,night] [--seeds 1,2,3,4]
        [--set backend.network_drift_sigmas=0]
        [--out runs/nees]
"""

import argparse
import dataclasses
import json
from pathlib import Path

from brightvo_core import runner
from brightvo_core.config import config_from_dict, flatten_config, load_config
from brightvo_core.datasets.simulator.sequence import simulate, SimulationSpec
from brightvo_core.evaluation.consistency import nees
from brightvo_core.fileio import write_text_atomic
import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]


def drive(out, condition, duration_s, seed, scale):
    """Return the drive's bag, simulated first unless one of the same spec is there."""
    folder = out / condition if seed == 1 else out / f'seed{seed}' / condition
    bag, spec = folder / 'sim.mcap', SimulationSpec(condition, duration_s, seed, scale,
                                                    compress=True)
    if not bag.exists() or not _same_spec(folder / 'simulation.json', spec):
        simulate(spec, folder, overwrite=True)
    return bag


def _same_spec(path, spec):
    """Whether the drive kept at ``path`` was simulated with ``spec`` (seed, length, size)."""
    try:
        kept = json.loads(path.read_text())['spec']
    except (OSError, ValueError, KeyError):
        return False
    return all(kept.get(k) == v for k, v in dataclasses.asdict(spec).items()
               if k in ('condition', 'duration_s', 'seed', 'scale'))


def run_one(bag, frontend, mono, config, adapt=None):
    """Run ``bag`` as ``brightvo run`` does; ``adapt(front end)`` may alter it first."""
    config = runner.bag_extrinsics(bag, config)
    frontend = runner.make_frontend(frontend, bag, config, mono=mono)
    if adapt is not None:
        adapt(frontend)
    result = runner.run_pass(bag, config, frontend)
    metrics = runner.metrics_against(result.states, result.ground_truth, config, odom=True)
    return result, metrics or {}


def plot(result, config, path, title):
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    est = runner.trajectory_of(result.states, odom=True)
    ref = runner.ground_truth_trajectory(result.ground_truth)
    covs = np.stack([s.odom_covariance_ros for s in result.states])
    figures = nees(est, covs, ref, round(config.evaluation.max_time_difference_s * 1e9))
    index = np.searchsorted(est.stamps_ns, figures.stamps_ns)
    t = (figures.stamps_ns - figures.stamps_ns[0]) * 1e-9
    fig, axes = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    sigma = np.sqrt(np.stack([np.diag(c)[:3] for c in covs[index]]))
    for axis, colour in zip('xyz', ('C0', 'C1', 'C2'), strict=True):
        i = 'xyz'.index(axis)
        axes[0].fill_between(t, -3 * sigma[:, i], 3 * sigma[:, i], color=colour, alpha=0.15)
        axes[0].plot(t, figures.position_error_m[:, i], color=colour, label=f'{axis} error')
    axes[0].set_ylabel('position error and 3 sigma (m)')
    axes[0].legend(ncol=3)
    axes[0].set_title(title)
    axes[1].semilogy(t, figures.position, label='position NEES (3 dof)')
    axes[1].semilogy(t, np.maximum(figures.yaw, 1e-6), label='yaw NEES (1 dof)', alpha=0.7)
    axes[1].axhline(3.0, color='k', lw=0.8, ls='--')
    axes[1].set_xlabel('time (s)')
    axes[1].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--conditions', default='day,dusk,night')
    parser.add_argument('--frontends', default='geometric,tracks')
    parser.add_argument('--cameras', default='stereo,mono')
    parser.add_argument('--duration', type=float, default=60.0)
    parser.add_argument('--seeds', default='1', help='comma-separated drive seeds')
    parser.add_argument('--scale', type=float, default=0.5)
    parser.add_argument('--config', default=str(ROOT / 'config' / 'sim.yaml'))
    parser.add_argument('--out', default='runs/nees')
    parser.add_argument('--set', action='append', default=[], metavar='NAME=VALUE',
                        help='a config parameter over --config, dotted (e.g. '
                             'backend.network_drift_sigmas=0); may repeat')
    args = parser.parse_args()
    out = Path(args.out)
    config = with_settings(load_config(args.config), args.set)
    config = dataclasses.replace(config, backend=dataclasses.replace(config.backend,
                                                                     mode='fused'))
    seeds = [int(x) for x in args.seeds.split(',')]
    print(f'{args.duration:.0f} s drives, seeds {args.seeds}, scale {args.scale}; published '
          'odometry, NEES against ground truth aligned at the first pose')
    print(f'{"seed":>4} {"condition":<9} {"front end":<10} {"cameras":<7} {"ATE m":>7} '
          f'{"ATE %":>6} {"NEES pos":>9} {"NEES yaw":>9} {"in 95%":>7} resets', flush=True)
    rows = []
    for seed in seeds:
        for condition in args.conditions.split(','):
            bag = drive(out, condition, args.duration, seed, args.scale)
            for frontend in args.frontends.split(','):
                for cameras in args.cameras.split(','):
                    rows.append(run_row(bag, seed, condition, frontend, cameras, config, out))
    if len(seeds) > 1:
        summarise(rows, out)
    write_text_atomic(out / 'consistency.json', json.dumps(rows, indent=1))


def with_settings(config, settings):
    """Return ``config`` with each NAME=VALUE of ``settings`` (YAML values) set."""
    values = flatten_config(config)
    for setting in settings:
        name, equals, value = setting.partition('=')
        if not equals or name not in values:
            raise SystemExit(f'--set {setting}: want NAME=VALUE with NAME a config parameter '
                             '(dotted, as in the node: backend.network_drift_sigmas)')
        values[name] = yaml.safe_load(value)
    return config_from_dict(values)


def run_row(bag, seed, condition, frontend, cameras, config, out):
    """Run one drive with one front end; print its line, plot it, return its figures."""
    result, m = run_one(bag, frontend, cameras == 'mono', config)
    row = {'seed': seed, 'condition': condition, 'frontend': frontend, 'cameras': cameras}
    head = f'{seed:>4} {condition:<9} {frontend:<10} {cameras:<7}'
    if 'nees_position_mean' not in m:
        print(f'{head} {m.get("error", "n/a")}', flush=True)
        return row
    row.update(ate_m=m['ate_rmse_m'], ate_pct=100 * m['ate_rmse_m'] / m['path_length_m'],
               nees_position=m['nees_position_mean'], nees_yaw=m['nees_yaw_mean'],
               in_95=m['nees_position_in_95pct'], resets=result.counters.get('resets', 0))
    print(f'{head} {row["ate_m"]:7.3f} {row["ate_pct"]:6.2f} {row["nees_position"]:9.2f} '
          f'{row["nees_yaw"]:9.2f} {row["in_95"]:7.2f} {row["resets"]}', flush=True)
    prefix = '' if seed == 1 else f'seed{seed}_'
    plot(result, config, out / f'{prefix}{condition}_{frontend}_{cameras}.png',
         f'{condition}, seed {seed}, {frontend}, {cameras} + IMU')
    return row


def summarise(rows, out):
    """Print each (condition, front end, cameras) row over the seeds: ATE, mean NEES."""
    groups = {}
    for row in rows:
        groups.setdefault((row['condition'], row['frontend'], row['cameras']), []).append(row)
    print(f'over seeds: {"condition":<9} {"front end":<10} {"cameras":<7} median ATE %  '
          'worst ATE %  mean NEES pos  mean NEES yaw  runs')
    ates = {}
    for (condition, frontend, cameras), group in groups.items():
        ate, position, yaw = (np.array([r.get(k, np.nan) for r in group], float)
                              for k in ('ate_pct', 'nees_position', 'nees_yaw'))
        ates[condition, frontend, cameras] = ate
        worst = np.nan if np.isnan(ate).any() else ate.max()  # a failed run is the worst
        print(f'{"":12}{condition:<9} {frontend:<10} {cameras:<7} {np.nanmedian(ate):12.2f} '
              f'{worst:12.2f} {np.nanmean(position):14.2f} {np.nanmean(yaw):14.2f} '
              f'{len(ate):5d}')
    plot_over_seeds(ates, out / 'ate_over_seeds.png')


def plot_over_seeds(groups, path):
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(max(6, 1.1 * len(groups)), 4))
    for i, ate in enumerate(groups.values()):
        ate = np.asarray(ate, float)
        ax.plot(np.full(len(ate), i), ate, 'o', alpha=0.7)
        ax.plot([i - 0.3, i + 0.3], [np.nanmedian(ate)] * 2, 'k-')
    ax.set_xticks(range(len(groups)), ['\n'.join(k) for k in groups], fontsize=8)
    ax.set_yscale('log')
    ax.set_ylabel('ATE, % of the path (one dot a seed, line: median)')
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


if __name__ == '__main__':
    main()
