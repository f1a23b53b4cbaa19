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

"""`brightvo bench`: one JSON object with the figures of every mode, measured in one run."""

import json

from brightvo_core.cli import main


def test_bench_prints_one_json_object_with_every_requested_mode(capsys):
    assert main(['bench', '--model', 'tiny', '--modes', 'fp32', 'int8', 'bf16', '--runs', '3',
                 '--height', '32', '--width', '64', '--json']) == 0
    result = json.loads(capsys.readouterr().out)
    assert result['config']['model'] == 'tiny' and result['config']['tokens'] == 8
    assert list(result['modes']) == ['fp32', 'int8', 'bf16']
    for mode, figures in result['modes'].items():
        for key in ('median_ms', 'p90_ms', 'speedup_vs_fp32', 'peak_rss_mb',
                    'preprocess_median_ms', 'cosine_vs_fp32', 'bitwise_repeatable'):
            assert key in figures, (mode, key)
        assert figures['p90_ms'] >= figures['median_ms'] > 0
        assert figures['bitwise_repeatable'], mode
    assert result['modes']['fp32']['speedup_vs_fp32'] == 1.0
    assert result['modes']['fp32']['cosine_vs_fp32'] > 0.999999
    assert result['modes']['bf16']['cosine_vs_fp32'] > 0.999


def test_bench_table_names_the_modes(capsys):
    assert main(['bench', '--model', 'tiny', '--modes', 'fp32', '--runs', '2', '--height',
                 '32', '--width', '32']) == 0
    out = capsys.readouterr().out
    assert 'tiny / early fusion, 32x32 (4 tokens)' in out and '\nfp32 ' in out
