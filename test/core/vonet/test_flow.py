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

"""The optical-flow auxiliary target: simulated depth, the flow it gives, the head, training."""

import csv

from brightvo_core.cli import main
from brightvo_core.datasets.kitti import depth_png, KittiSequence, read_depth_png
from brightvo_core.datasets.simulator.sequence import simulate, SimulationSpec
from brightvo_core.errors import DatasetError, ModelError
from brightvo_core.evaluation.trajectory import read_kitti
from brightvo_core.geometry import make_transform, relative_transform
from brightvo_core.vonet.checkpoint import load_checkpoint
from brightvo_core.vonet.config import ModelConfig
from brightvo_core.vonet.data import PairDataset, SequencePairs
from brightvo_core.vonet.flow import cell_grid, FlowHead, pair_flow
from brightvo_core.vonet.training import flow_scale, train, TrainConfig
import cv2
import numpy as np
import pytest
import torch


@pytest.fixture(scope='module')
def drive(tmp_path_factory):
    root = tmp_path_factory.mktemp('depth') / 'day'
    assert main(['simulate', '--condition', 'day', '--duration', '6', '--seed', '7',
                 '--scale', '0.25', '--mono', '--depth', '--out', str(root)]) == 0
    return root


def test_depth_maps_round_trip_in_the_kitti_format(tmp_path):
    depth = np.array([[0.0, 1.0, 12.34], [254.9, 300.0, -1.0]])
    cv2.imwrite(str(tmp_path / 'd.png'), depth_png(depth))
    back = read_depth_png(tmp_path / 'd.png')
    # 1/256 m steps; the sky (0), beyond the format's 255.99 m and negative are "no depth"
    assert np.allclose(back, [[0.0, 1.0, 12.34], [254.9, 0.0, 0.0]], atol=1 / 512)
    cv2.imwrite(str(tmp_path / 'grey.png'), np.zeros((2, 2), np.uint8))
    with pytest.raises(DatasetError, match='grey.png'):
        read_depth_png(tmp_path / 'grey.png')


def test_depth_is_refused_through_a_distorting_lens():
    with pytest.raises(DatasetError, match='undistorted'):
        SimulationSpec(depth=True, distortion=(-0.1, 0.01, 0.0, 0.0)).validate()


def test_flow_of_a_sideways_step_in_front_of_a_wall_is_fx_t_over_z():
    K = np.array([[100.0, 0, 40], [0, 100.0, 30], [0, 0, 1]])
    depth = np.full((60, 80), 5.0)
    depth[:10] = 0.0  # sky: no target there
    T = make_transform(np.eye(3), [0.5, 0.0, 0.0])  # the camera moved 0.5 m to its right
    flow, valid = pair_flow(depth, K, T, size=(30, 40), cells=(15, 20))
    # the wall moves left by fx * 0.5 / 5 = 10 px at 80 px wide, 5 px at the 40 px input
    assert np.allclose(flow[0][valid], -5.0, atol=1e-4) and np.allclose(flow[1][valid], 0.0)
    # 4 x 4 pixels a cell: rows 0-7 are sky, 8-11 half sky (still a target), the rest wall
    assert not valid[:2].any() and valid[2:].all()


def test_the_flow_of_simulated_depth_warps_the_next_frame_onto_the_previous(drive):
    seq = KittiSequence(drive, '00')
    poses = read_kitti(drive / 'poses' / '00.txt').poses
    i = 45  # under way (the drive starts standing for 2 s)
    previous, current = (cv2.imread(str(seq.images[k]), 0).astype(np.float32)
                         for k in (i, i + 1))
    depth = read_depth_png(drive / 'sequences' / '00' / 'depth_0' / f'{i:06d}.png')
    h, w = depth.shape
    T = relative_transform(poses[i], poses[i + 1])
    flow, valid = pair_flow(depth, seq.intrinsics.K, T, (h, w), (h, w))
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    inside = valid & (u + flow[0] > 1) & (u + flow[0] < w - 2) & (v + flow[1] > 1) & (
        v + flow[1] < h - 2)

    def error(sign):
        warped = cv2.remap(current, u + sign * flow[0], v + sign * flow[1], cv2.INTER_LINEAR)
        return np.abs(warped - previous)[inside].mean()
    assert np.median(np.hypot(*flow)[inside]) > 1.0  # a real motion, not a standstill
    # the warp leaves sensor noise; no warp and the reversed warp leave the motion too
    assert error(1) < 0.6 * np.abs(current - previous)[inside].mean()
    assert error(1) < 0.6 * error(-1)


def test_pairs_carry_flow_where_the_sequence_has_depth(drive, tmp_path):
    seq = SequencePairs.load(f'{drive}:00', 32, 96)
    assert seq.flow.shape == (len(seq), 2, *cell_grid(32, 96, 16)) == (len(seq), 2, 8, 24)
    *_, flow, valid = PairDataset([seq])[45]
    assert valid.float().mean() > 0.5 and flow[:, valid].abs().max() > 0.5
    # a sequence without depth: no valid cell, so no flow loss on it
    simulate(SimulationSpec('day', duration_s=2.0, seed=8, scale=0.25, stereo=False),
             tmp_path / 'plain')
    *_, valid = PairDataset([SequencePairs.load(f'{tmp_path / "plain"}:00', 32, 96)])[3]
    assert valid.shape == (8, 24) and not valid.any()


def test_drives_that_only_stand_train_with_the_flow_loss(tmp_path):
    # a 2 s drive from rest has no flow at all: its spread is 0, and the loss divides by it
    simulate(SimulationSpec('day', duration_s=2.0, seed=8, scale=0.25, stereo=False,
                            depth=True), tmp_path / 'still')
    seq = SequencePairs.load(f'{tmp_path / "still"}:00', 32, 96)
    assert seq.flow_valid.any() and not seq.flow[seq.flow_valid.unsqueeze(1).expand_as(
        seq.flow)].abs().max() > 0.5
    assert flow_scale([seq]) == 1.0
    spec = f'{tmp_path / "still"}:00'
    assert main(['train', '--train', spec, '--out', str(tmp_path / 'run'), '--height', '32',
                 '--width', '96', '--batch-size', '4', '--epochs', '1', '--augment', '0',
                 '--flow-weight', '1']) == 0
    with open(tmp_path / 'run' / 'metrics.csv', newline='') as stream:
        assert all(np.isfinite(float(r['train_loss'])) for r in csv.DictReader(stream))


def test_the_head_puts_each_tokens_cells_under_its_patch():
    head = FlowHead(dim=4, grid=(2, 3))
    with torch.no_grad():
        head.proj.weight.zero_()
        head.proj.bias.zero_()
        head.proj.weight[:16, 0] = 1.0  # x flow of all 16 cells = the token's first feature
    tokens = torch.zeros(1, 6, 4)
    tokens[0, :, 0] = torch.arange(6.0)  # token k = row k // 3, column k % 3
    flow = head(tokens)
    assert flow.shape == (1, 2, 8, 12)
    expected = torch.arange(6.0).view(2, 3).repeat_interleave(4, 0).repeat_interleave(4, 1)
    assert torch.equal(flow[0, 0], expected) and not flow[0, 1].any()


def test_training_with_the_flow_loss_lowers_it(drive, tmp_path):
    spec = f'{drive}:00'
    assert main(['train', '--train', spec, '--val', spec, '--out', str(tmp_path), '--height',
                 '32', '--width', '96', '--batch-size', '8', '--epochs', '3', '--lr', '1e-3',
                 '--augment', '0', '--flow-weight', '1']) == 0
    with open(tmp_path / 'metrics.csv', newline='') as stream:
        log = list(csv.DictReader(stream))
    flow = [float(r['train_flow_loss']) for r in log]
    # L1 in units of the flow's spread: ~1 for a head that says 0, lower once it has learnt
    assert flow[-1] < 0.8 * flow[0], flow
    state = torch.load(tmp_path / 'last.pt', weights_only=True)
    assert 'flow_head' in state and float(state['flow_head']['scale']) > 0.5
    # the checkpoint is the paper's network alone; a run is resumed with its own flow weight
    model, _, _ = load_checkpoint(tmp_path / 'best.safetensors')
    assert not any('flow' in name for name in model.state_dict())
    cli_model = ModelConfig(size='tiny', image_height=32, image_width=96)  # the CLI's model
    with pytest.raises(ModelError, match='trained with the flow loss; resume with the same'):
        train(cli_model, [spec], [], tmp_path, TrainConfig(epochs=4), resume=True,
              progress=False)
