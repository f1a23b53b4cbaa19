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

"""`brightvo evaluate-suite`: sequences x configurations -> tables, plots; failures are rows."""

import json
from pathlib import Path

from brightvo_core.cli import main
from brightvo_core.errors import ConfigError
from brightvo_core.evaluation.suite import load_suite
import pytest

ROOT = Path(__file__).resolve().parents[3]

SUITE = """
name: tiny
config: {config}
sequences:
  - {{name: day, condition: day, simulate: {{duration: 4, seed: 3, scale: 0.2}}}}
  - {{name: night, condition: night, simulate: {{duration: 4, seed: 3, scale: 0.2}}}}
  - {{name: lost, condition: day, bag: missing.mcap}}
configurations:
  - {{name: geometric+imu, frontend: geometric}}
  - {{name: imu, frontend: none}}
  - {{name: broken-net, frontend: brightvo, checkpoint: {missing}}}
quoted:
  - {{system: Someone, source: 'A paper, Table 1', sequence: day, ate_rmse_m: 9.5}}
"""


@pytest.fixture(scope='module')
def report(tmp_path_factory):
    root = tmp_path_factory.mktemp('suite')
    suite = root / 'tiny.yaml'
    suite.write_text(SUITE.format(config=ROOT / 'config' / 'sim.yaml',
                                  missing=root / 'none.safetensors'))
    assert main(['evaluate-suite', str(suite), '--out', str(root / 'out')]) == 0
    return root / 'out'


def test_every_run_is_a_row_and_failures_carry_their_error(report):
    rows = json.loads((report / 'results.json').read_text())['rows']
    assert len(rows) == 9
    by = {(r['sequence'], r['configuration']): r for r in rows}
    assert by['day', 'geometric+imu']['error'] is None
    assert by['day', 'geometric+imu']['ate_rmse_m'] < by['day', 'imu']['ate_rmse_m']
    assert 'none.safetensors: no such checkpoint' in by['night', 'broken-net']['error']
    assert all(by['lost', c]['error'] for c in ('geometric+imu', 'imu', 'broken-net'))
    assert by['night', 'imu']['frames_per_s'] > 0
    assert 'smoother' in by['night', 'geometric+imu']['stage_median_ms']


def test_report_has_the_tables_plots_and_quoted_rows(report):
    text = (report / 'report.md').read_text()
    for title in ('## ATE RMSE (m, SE(3)-aligned)', '## KITTI t_rel (%) / r_rel (deg/100 m)',
                  '## ATE relative to the day sequence (day)', '## Speed', '## Failed runs'):
        assert title in text, title
    assert '| configuration | day (day) | night (night) | lost (day) |' in text
    assert 'Someone (quoted: A paper, Table 1) | 9.500 |' in text
    assert '<table>' in (report / 'report.html').read_text()
    for name in ('trajectories.png', 'error_vs_distance.png'):
        assert (report / name).stat().st_size > 10_000, name
    assert (report / 'runs' / 'day' / 'geometric+imu' / 'trajectory.tum').exists()


def test_shipped_suites_parse():
    for path in sorted((ROOT / 'suites').glob('*.yaml')):
        suite = load_suite(path)
        assert suite.sequences and suite.configurations, path
    sim = load_suite(ROOT / 'suites' / 'sim_conditions.yaml')
    assert [s.condition for s in sim.sequences] == ['day', 'dusk', 'night', 'midnight', 'rain']


@pytest.mark.parametrize('text, words', [
    ('sequences: []\nconfigurations: [{name: a}]', 'sequences: expected a non-empty list'),
    ('sequences: [{name: a, bag: x.mcap, simulate: {}}]\nconfigurations: [{name: a}]',
     'exactly one of'),
    ('sequences: [{name: a, bag: x.mcap}]\nconfigurations: [{name: a, fronted: geometric}]',
     "unknown keys \\['fronted'\\]"),
    ('sequences: [{name: a, bag: x.mcap}]\nconfigurations: [{name: a, frontend: orb}]',
     "frontend 'orb'"),
    ('sequences: [{name: a, bag: x}, {name: a, bag: y}]\nconfigurations: [{name: c}]',
     'sequence names must be unique'),
    ('sequences: [unclosed', 'not valid YAML'),
])
def test_bad_suite_files_name_file_and_entry(tmp_path, text, words):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(ConfigError, match=words):
        load_suite(path)


def test_partial_and_empty_runs_are_marked_not_compared():
    from brightvo_core.evaluation.suite import Configuration, SequenceSpec, Suite
    from brightvo_core.evaluation.suite_report import tables

    suite = Suite('s', (SequenceSpec('day', 'day', 'bag', {'path': 'x'}),),
                  (Configuration('a'), Configuration('b'), Configuration('c')))
    rows = [{'sequence': 'day', 'configuration': 'a', 'error': None, 'n_poses': 21,
             'frames': 600, 'ate_rmse_m': 1.4},
            {'sequence': 'day', 'configuration': 'b', 'error': None, 'n_poses': None},
            {'sequence': 'day', 'configuration': 'c', 'error': None, 'n_poses': 590,
             'frames': 600, 'ate_rmse_m': 0.5}]
    _, _, body, _ = tables(suite, rows)[0]
    assert body == [['a', '1.400 (4% of frames)'], ['b', 'no estimate'], ['c', '0.500']]
