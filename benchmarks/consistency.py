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

For each condition a drive is simulated (kept in OUT/<condition>/ for the next run) and run
with each front end, stereo + IMU and mono + IMU, as `brightvo run` does. Prints ATE (SE(3)
aligned, m and % of the path) and the mean NEES of the published odometry (`fused_odom`)
against ground truth aligned at the first pose (goal: between 1 and 9, a consistent
estimator gives 3 for position and 1 for yaw), and plots each run's position error with its
3-sigma bound (OUT/<condition>_<front end>_<cameras>.png). From the project root:

    .venv/bin/python benchmarks/consistency.py [--conditions day,dusk,night] [--out runs/nees]
"""

import argparse
import dataclasses
from pathlib import Path

from brightvo_core import runner
from brightvo_core.config import load_config
from brightvo_core.datasets.simulator.sequence import simulate, SimulationSpec
from brightvo_core.evaluation.consistency import nees
import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def drive(out, condition, duration_s, seed, scale):
    bag = out / condition / 'sim.mcap'
    if not bag.exists():
        simulate(SimulationSpec(condition, duration_s, seed, scale, compress=True),
                 out / condition, overwrite=True)
    return bag


def run_one(bag, frontend, mono, config):
    config = runner.bag_extrinsics(bag, config)
    result = runner.run_pass(bag, config, runner.make_frontend(frontend, bag, config, mono=mono))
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
    parser.add_argument('--seed', type=int, default=1)
    parser.add_argument('--scale', type=float, default=0.5)
    parser.add_argument('--config', default=str(ROOT / 'config' / 'sim.yaml'))
    parser.add_argument('--out', default='runs/nees')
    args = parser.parse_args()
    out = Path(args.out)
    config = load_config(args.config)
    config = dataclasses.replace(config, backend=dataclasses.replace(config.backend,
                                                                     mode='fused'))
    print(f'{args.duration:.0f} s drives, seed {args.seed}, scale {args.scale}; published '
          'odometry, NEES against ground truth aligned at the first pose')
    print(f'{"condition":<9} {"front end":<10} {"cameras":<7} {"ATE m":>7} {"ATE %":>6} '
          f'{"NEES pos":>9} {"NEES yaw":>9} {"in 95%":>7} resets', flush=True)
    for condition in args.conditions.split(','):
        bag = drive(out, condition, args.duration, args.seed, args.scale)
        for frontend in args.frontends.split(','):
            for cameras in args.cameras.split(','):
                result, m = run_one(bag, frontend, cameras == 'mono', config)
                if 'nees_position_mean' not in m:
                    print(f'{condition:<9} {frontend:<10} {cameras:<7} {m.get("error", "n/a")}')
                    continue
                print(f'{condition:<9} {frontend:<10} {cameras:<7} {m["ate_rmse_m"]:7.3f} '
                      f'{100 * m["ate_rmse_m"] / m["path_length_m"]:6.2f} '
                      f'{m["nees_position_mean"]:9.2f} {m["nees_yaw_mean"]:9.2f} '
                      f'{m["nees_position_in_95pct"]:7.2f} '
                      f'{result.counters.get("resets", 0)}', flush=True)
                plot(result, config, out / f'{condition}_{frontend}_{cameras}.png',
                     f'{condition}, {frontend}, {cameras} + IMU')


if __name__ == '__main__':
    main()
