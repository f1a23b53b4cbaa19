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

"""Reading a bag back for assertions: every message value, grouped by topic."""

from brightvo_core.datasets.rosbag import BagReader


def read_back(path):
    """Return {topic: [core values in time order]} of a bag."""
    values = {}
    with BagReader(path) as bag:
        for message in bag.messages():
            values.setdefault(message.topic, []).append(message.value)
    return values
