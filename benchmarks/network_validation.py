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
Validation figures of a network checkpoint, one row per held-out KITTI-layout sequence.

The network's relative poses are chained without IMU or smoother (what the front end alone
is worth): loss, KITTI t_rel / r_rel, ATE (SE(3)-aligned) and the NEES of the motion over
20-pair runs with the checkpoint's calibrated variances (6 when they fit) per sequence. Run
from the root:

    .venv/bin/python benchmarks/network_validation.py CHECKPOINT ROOT:SEQ [ROOT:SEQ ...]
"""

import argparse

from brightvo_core.vonet.checkpoint import load_checkpoint
from brightvo_core.vonet.data import SequencePairs
from brightvo_core.vonet.training import sequence_figures


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('checkpoint')
    parser.add_argument('sequences', nargs='+', metavar='ROOT:SEQ')
    args = parser.parse_args()
    model, config, info = load_checkpoint(args.checkpoint)
    print(f'{args.checkpoint}: {config.size} / {config.fusion}, {config.image_height}x'
          f'{config.image_width}, epoch {info.get("epoch", "?")}')
    print(f'{"sequence":<44} {"loss":>7} {"t_rel %":>8} {"r_rel":>8} {"ATE m":>7} '
          f'{"NEES":>7}')
    for spec in args.sequences:
        seq = SequencePairs.load(spec, config.image_height, config.image_width)
        f = sequence_figures(model, seq)
        print(f'{spec:<44} {f["loss"]:7.3f} {f["t_rel_pct"]:8.2f} '
              f'{f["r_rel_deg_per_100m"]:8.2f} {f["ate_m"]:7.2f} {f["nees"]:7.2f}')


if __name__ == '__main__':
    main()
