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

"""Shared fixtures: the team's reference data at ../shared/data, skipped where absent."""

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = ROOT.parent / 'shared' / 'data'


def shared_path(*parts):
    """Return a path under ../shared/data, or skip naming what is missing."""
    path = SHARED_DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f'reference data not present: {path} (only on the team machines and CI)')
    return path


@pytest.fixture
def evo_data():
    return shared_path('trajectories', 'evo_test_data')


@pytest.fixture
def kitti_head():
    return shared_path('kitti_odometry_head', 'dataset')


@pytest.fixture(scope='session')
def euroc_bag(tmp_path_factory):
    """Return the real EuRoC snippet converted to a bag (as `brightvo convert euroc`)."""
    from brightvo_core.cli import main

    mav0 = shared_path('euroc_V1_01_micro', 'mav0')
    bag = tmp_path_factory.mktemp('euroc') / 'euroc.mcap'
    assert main(['convert', 'euroc', str(mav0), '--out', str(bag)]) == 0
    return bag
