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
Accuracy per lighting condition: simulate each, run the classical stereo front end + IMU.

For each condition a 60 s drive (same seed, so the same route) is simulated at half KITTI
size and run three ways (fused, VO only, IMU only), as `brightvo run` does. Prints ATE (SE(3)
alignment) and KITTI t_rel per condition and mode. Run from the project root (~10 min):

    .venv/bin/python benchmarks/sim_conditions.py [--duration 60] [--scale 0.5] [--seed 1]
"""

import argparse
import dataclasses
from pathlib import Path
import tempfile

from brightvo_core import runner
from brightvo_core.config import BrightVOConfig
from brightvo_core.datasets.simulator.render import CONDITIONS
from brightvo_core.datasets.simulator.sequence import simulate, SimulationSpec


def run_modes(bag):
    config = runner.bag_extrinsics(bag, BrightVOConfig())
    rows = {}
    for mode in ('fused', 'vo', 'imu'):
        cfg = dataclasses.replace(config, backend=dataclasses.replace(config.backend, mode=mode))
        frontend = None if mode == 'imu' else runner.make_frontend('geometric', bag, cfg)
        result = runner.run_pass(bag, cfg, frontend)
        rows[mode] = (runner.metrics_against(result.states, result.ground_truth, cfg) or {},
                      result.counters.get('resets', 0))
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--duration', type=float, default=60.0)
    parser.add_argument('--scale', type=float, default=0.5)
    parser.add_argument('--seed', type=int, default=1)
    args = parser.parse_args()
    print(f'{args.duration:.0f} s drives, seed {args.seed}, scale {args.scale}')
    print(f'{"condition":<10} {"mode":<6} {"ATE m":>8} {"t_rel %":>8} {"r_rel":>8} resets')
    with tempfile.TemporaryDirectory() as tmp:
        for condition in CONDITIONS:
            out = Path(tmp) / condition
            simulate(SimulationSpec(condition, args.duration, args.seed, args.scale,
                                    compress=True), out)
            for mode, (m, resets) in run_modes(out / 'sim.mcap').items():
                print(f'{condition:<10} {mode:<6} {m.get("ate_rmse_m", float("nan")):8.3f} '
                      f'{m.get("kitti_t_rel_pct", float("nan")):8.2f} '
                      f'{m.get("kitti_r_rel_deg_per_100m", float("nan")):8.2f} {resets}',
                      flush=True)


if __name__ == '__main__':
    main()
