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
Parity with evo's stored results on its own test data (KITTI 00, ORB-SLAM2 and S-PTAM).

``res_files/*_ape.zip``: APE translation with SE(3) Umeyama alignment; ``*_rpe.zip``: RPE
translation for delta = 10 m over consecutive pairs. The ``*_rpe-for-each.zip`` files come from
a different setup (their per-delta means are 6-7x what any RPE definition gives on these files)
and are not compared.
"""

import json
import zipfile

from brightvo_core.evaluation.metrics import (
    AbsoluteTrajectoryError,
    KittiOdometryError,
    RelativePoseError,
)
from brightvo_core.evaluation.trajectory import read_kitti
import numpy as np
import pytest

# evo's name -> ours
STATS = {'rmse': 'rmse', 'mean': 'mean', 'median': 'median', 'std': 'std', 'min': 'minimum',
         'max': 'maximum', 'sse': 'sse'}
ESTIMATES = {'orb': 'KITTI_00_ORB.txt', 'sptam': 'KITTI_00_SPTAM.txt'}


def stored(evo_data, name):
    with zipfile.ZipFile(evo_data / 'res_files' / f'{name}.zip') as archive:
        stats = json.loads(archive.read('stats.json'))
        errors = np.load(archive.open('error_array.npz'))
    return stats, np.asarray(errors)


def load(evo_data, key):
    return read_kitti(evo_data / ESTIMATES[key]), read_kitti(evo_data / 'KITTI_00_gt.txt')


@pytest.mark.parametrize('key', ESTIMATES)
def test_ape_se3_matches_evo(evo_data, key):
    est, ref = load(evo_data, key)
    result = AbsoluteTrajectoryError('se3').compute(est, ref)
    stats, errors = stored(evo_data, f'{key}_ape')
    np.testing.assert_allclose(result.errors, errors, rtol=1e-6)
    for evo_name, name in STATS.items():
        assert getattr(result.stats, name) == pytest.approx(stats[evo_name], rel=1e-6), name


@pytest.mark.parametrize('key', ESTIMATES)
def test_rpe_10m_consecutive_matches_evo(evo_data, key):
    est, ref = load(evo_data, key)
    trans, _ = RelativePoseError(10.0, 'm').compute(est, ref)
    stats, errors = stored(evo_data, f'{key}_rpe')
    assert trans.stats.n == len(errors)
    np.testing.assert_allclose(trans.errors, errors, rtol=1e-6)
    for evo_name, name in STATS.items():
        assert getattr(trans.stats, name) == pytest.approx(stats[evo_name], rel=1e-6), name


def test_kitti_figures_of_orb_slam2_match_its_paper(evo_data):
    # Mur-Artal & Tardos, ORB-SLAM2 (T-RO 2017), Table II, stereo KITTI 00: 0.70 %, 0.25 deg/100m
    est, ref = load(evo_data, 'orb')
    t_rel, r_rel = KittiOdometryError().compute(est, ref)
    assert round(t_rel.stats.mean, 2) == 0.70
    assert round(r_rel.stats.mean, 2) == 0.25
