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
The node tests must run in CI: there a skip under test/ros is a failure.

A developer machine without ROS skips them with the reason; CI (``CI`` set) installs the
Jazzy wheels (requirements-ros.txt), so a skip there means a broken install, not a missing ROS.
"""

import os

import pytest


def _strict():
    return os.environ.get('CI', '').lower() not in ('', '0', 'false')


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if _strict() and report.skipped:
        report.outcome = 'failed'
        report.longrepr = f'skipped under CI, where the node tests must run: {report.longrepr}'


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    outcome = yield
    report = outcome.get_result()
    if _strict() and report.skipped:  # a module-level importorskip (rclpy missing)
        report.outcome = 'failed'
        report.longrepr = f'skipped under CI, where the node tests must run: {report.longrepr}'
