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
The `brightvo` command as a user runs it.

A real subprocess where the behaviour is about the process (exit codes, streams), main()
otherwise.
"""

import json
from pathlib import Path
import subprocess
import sys

from brightvo_core.cli import main
import pytest

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE_EST = ROOT / 'examples' / 'loop_est.tum'
EXAMPLE_GT = ROOT / 'examples' / 'loop_gt.tum'
JSON_KEYS = {'ate_rmse_m', 'rpe_trans_m', 'rpe_rot_deg', 'kitti_t_rel_pct',
             'kitti_r_rel_deg_per_100m', 'n_poses', 'alignment'}


def run_cli(*args):
    return subprocess.run([sys.executable, '-m', 'brightvo_core.cli', *map(str, args)],
                          capture_output=True, text=True, timeout=120)


def test_evaluate_json_on_the_bundled_example(capsys):
    assert main(['evaluate', '--est', str(EXAMPLE_EST), '--gt', str(EXAMPLE_GT), '--json']) == 0
    result = json.loads(capsys.readouterr().out)
    assert JSON_KEYS <= set(result)
    assert result['alignment'] == 'se3'
    assert result['n_poses'] == 600
    assert 0.1 < result['ate_rmse_m'] < 10.0


def test_evaluate_table_states_alignment_and_writes_plot(tmp_path, capsys):
    plot = tmp_path / 'top.png'
    assert main(['evaluate', '--est', str(EXAMPLE_EST), '--gt', str(EXAMPLE_GT),
                 '--align', 'sim3', '--plot', str(plot)]) == 0
    out = capsys.readouterr().out
    assert 'ATE RMSE (sim3 alignment, scale' in out
    assert plot.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_evaluate_kitti_00_orb_against_ground_truth(evo_data, capsys):
    assert main(['evaluate', '--est', str(evo_data / 'KITTI_00_ORB.txt'),
                 '--gt', str(evo_data / 'KITTI_00_gt.txt'), '--json']) == 0
    result = json.loads(capsys.readouterr().out)
    assert result['n_poses'] == 4541
    assert result['ate_rmse_m'] == pytest.approx(1.3034497145650266, rel=1e-6)  # evo's value


def test_user_error_is_one_line_and_exit_2(tmp_path):
    proc = run_cli('evaluate', '--est', tmp_path / 'missing.txt', '--gt', EXAMPLE_GT)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f'brightvo evaluate: error: {tmp_path / "missing.txt"}: file not found']
    assert 'Traceback' not in proc.stderr


def test_bad_row_is_reported_with_file_and_line(tmp_path, capsys):
    bad = tmp_path / 'bad.tum'
    bad.write_text('1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 1\n')
    assert main(['evaluate', '--est', str(bad), '--gt', str(EXAMPLE_GT)]) == 2
    assert 'bad.tum:2: expected 8 values' in capsys.readouterr().err


def test_info_lists_topics(tmp_path, capsys):
    from brightvo_core.datasets.rosbag import BagWriter
    from brightvo_core.types import ImuSample

    with BagWriter(tmp_path / 'b.mcap') as bag:
        for i in range(3):
            bag.write('/imu', i + 1, bag.encoder.imu(ImuSample(i + 1, [0, 0, 0], [0, 0, 9.8])))
    assert main(['info', str(tmp_path / 'b.mcap')]) == 0
    out = capsys.readouterr().out
    assert '/imu' in out and 'sensor_msgs/msg/Imu' in out and ' 3 ' in out


def test_console_script_is_installed():
    script = Path(sys.executable).parent / 'brightvo'
    if not script.exists():
        pytest.skip(f'no console script beside {sys.executable} (colcon installs it under '
                    'lib/brightvo_ros instead)')
    proc = subprocess.run([script, '--version'], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.startswith('brightvo ')
