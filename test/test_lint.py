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
Linters as tests: ruff (line length 99), the ament trio, and the licence header.

The ament tests are the ones colcon runs on a ROS 2 install; here they use the ament_flake8 and
ament_pep257 releases on PyPI and skip (with the reason) where a linter is not installed.
"""

import importlib.util
from pathlib import Path
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]
# Only the project's own sources: a virtual environment inside the checkout must not be linted.
SOURCES = ['brightvo_core', 'brightvo_ros', 'test', 'launch', 'examples', 'benchmarks', 'setup.py']
HEADER = [
    '# Licensed under the Apache License, Version 2.0 (the "License");',
    '# you may not use this file except in compliance with the License.',
]


def source_paths():
    return [str(ROOT / p) for p in SOURCES if (ROOT / p).exists()]


def python_files():
    for entry in SOURCES:
        path = ROOT / entry
        yield from ([path] if path.is_file() else sorted(path.rglob('*.py')))


def require(module, where='pip install -r requirements-test.txt'):
    if importlib.util.find_spec(module) is None:
        pytest.skip(f'{module} is not installed ({where})')


@pytest.mark.linter
def test_ruff():
    require('ruff')
    proc = subprocess.run([sys.executable, '-m', 'ruff', 'check', '--no-cache',
                           *source_paths()], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout + proc.stderr


@pytest.mark.linter
def test_flake8():
    require('ament_flake8')
    from ament_flake8.main import main_with_errors

    rc, errors = main_with_errors(argv=source_paths())
    assert rc == 0, f'{len(errors)} flake8 errors:\n' + '\n'.join(errors)


@pytest.mark.linter
def test_pep257():
    require('ament_pep257')
    from ament_pep257.main import main

    assert main(argv=source_paths()) == 0, 'pep257 found docstring errors (see output)'


@pytest.mark.linter
def test_copyright():
    require('ament_copyright', 'it ships with ROS 2 only; the header test below stands in')
    from ament_copyright.main import main

    assert main(argv=source_paths()) == 0, 'files without a copyright/licence header'


def test_every_python_file_has_the_licence_header():
    missing = [str(p.relative_to(ROOT)) for p in python_files()
               if not all(line in p.read_text().splitlines()[:14] for line in HEADER)]
    assert missing == []
