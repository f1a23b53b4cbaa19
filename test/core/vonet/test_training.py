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

"""`brightvo train` on simulated KITTI-layout sequences: the loss falls, runs resume, DDP works."""

import csv
import dataclasses
import os
from pathlib import Path
import subprocess
import sys

from brightvo_core.cli import main
from brightvo_core.datasets.simulator.sequence import simulate, SimulationSpec
from brightvo_core.errors import BrightVOError, DatasetError
from brightvo_core.vonet.checkpoint import load_checkpoint
from brightvo_core.vonet.config import ModelConfig
from brightvo_core.vonet.data import (
    low_light,
    PairDataset,
    parse_sequence,
    SequencePairs,
    TurnWeightedSampler,
)
from brightvo_core.vonet.training import sequence_figures, train, TrainConfig
from brightvo_core.vonet.weights import resample_positions
import numpy as np
import pytest
import torch

SMALL = ModelConfig(size='tiny', image_height=32, image_width=96, drop_path=0.0)


@pytest.fixture(scope='module')
def sequences(tmp_path_factory):
    root = tmp_path_factory.mktemp('sim')
    specs = []
    for name, condition, seed in (('a', 'day', 5), ('b', 'night', 6)):
        simulate(SimulationSpec(condition, duration_s=4.0, seed=seed, scale=0.2), root / name)
        specs.append(f'{root / name}:00')
    return specs


def rows(path):
    with open(path, newline='') as stream:
        return list(csv.DictReader(stream))


def test_tiny_model_loss_falls_and_the_best_checkpoint_loads(sequences, tmp_path):
    config = TrainConfig(epochs=4, batch_size=8, lr=1e-3, augment=0.0, warmup_fraction=0.1)
    train(SMALL, sequences[:1], sequences[1:], tmp_path, config, progress=False)
    log = rows(tmp_path / 'metrics.csv')
    assert [int(r['epoch']) for r in log] == [1, 2, 3, 4]
    losses = [float(r['train_loss']) for r in log]
    assert losses[-1] < losses[0] - 0.2, losses
    assert all(np.isfinite(float(r['val_loss'])) and float(r['val_ate_m']) >= 0 for r in log)
    model, model_config, info = load_checkpoint(tmp_path / 'best.safetensors')
    assert model_config == SMALL and info['train'] == sequences[:1]
    _, _, last = load_checkpoint(tmp_path / 'last.safetensors')
    assert last['epoch'] == 4
    seq = SequencePairs.load(sequences[0], 32, 96)
    assert torch.allclose(model.target_mean, torch.as_tensor(seq.targets.mean(0),
                                                             dtype=torch.float32), atol=1e-6)
    # one scale per group: translation axes share theirs, rotation axes theirs
    std = seq.targets.std(0)
    assert torch.allclose(model.target_std[:3], torch.tensor(
        float(np.sqrt(np.mean(std[:3] ** 2)))).expand(3), rtol=1e-5)
    assert model.target_std[3] == model.target_std[5]
    # variances calibrated on the held-out sequence: there, error^2 / variance averages 1 per
    # axis, so the 6-dof NEES is 6; the factors travel in the checkpoint
    assert np.allclose(model.variance_scale.numpy(), info['variance_scale'], rtol=1e-6)
    assert not torch.allclose(model.variance_scale, torch.ones(6))
    held_out = sequence_figures(model, SequencePairs.load(sequences[1], 32, 96))
    assert held_out['nees'] == pytest.approx(6.0, rel=1e-3)
    assert float(log[-1]['val_nees_raw']) > 0


def test_calibrate_writes_a_checkpoint_whose_variances_fit_held_out_errors(
        sequences, tmp_path, capsys):
    train(SMALL, sequences[:1], [], tmp_path, TrainConfig(epochs=1, batch_size=8),
          progress=False)
    out = tmp_path / 'calibrated.safetensors'
    assert main(['calibrate', str(tmp_path / 'best.safetensors'), '--val', sequences[1],
                 '--out', str(out), '--window', '5', '--fp16']) == 0
    assert 'NEES before' in capsys.readouterr().out
    model, _, info = load_checkpoint(out)
    assert info['calibration']['window_pairs'] == 5 and info['calibration']['val'] == [
        sequences[1]]
    assert out.stat().st_size < 0.6 * (tmp_path / 'best.safetensors').stat().st_size
    # float16 storage rounds the factors a little; NEES over runs of 5 pairs is then ~6
    figures = sequence_figures(model, SequencePairs.load(sequences[1], 32, 96),
                               TrainConfig(calibration_window=5))
    assert figures['nees'] == pytest.approx(6.0, rel=0.01)


def test_a_run_resumes_where_it_stopped_and_refuses_to_overwrite(sequences, tmp_path):
    args = ['train', '--train', sequences[0], '--val', sequences[1], '--out', str(tmp_path),
            '--height', '32', '--width', '96', '--batch-size', '8', '--augment', '0']
    assert main([*args, '--epochs', '1']) == 0
    assert main([*args, '--epochs', '2']) == 2  # last.pt exists, no --resume
    assert main([*args, '--epochs', '2', '--resume']) == 0
    assert [r['epoch'] for r in rows(tmp_path / 'metrics.csv')] == ['1', '2']


def test_a_different_architecture_does_not_resume(sequences, tmp_path):
    train(SMALL, sequences[:1], [], tmp_path, TrainConfig(epochs=1, batch_size=8),
          progress=False)
    other = ModelConfig(size='tiny', fusion='joint', image_height=32, image_width=96)
    with pytest.raises(BrightVOError, match='another architecture'):
        train(other, sequences[:1], [], tmp_path, TrainConfig(epochs=2), resume=True,
              progress=False)


def test_two_processes_train_with_ddp_over_gloo(sequences, tmp_path):
    env = dict(os.environ, OMP_NUM_THREADS='1')
    proc = subprocess.run(
        [sys.executable, '-m', 'torch.distributed.run', '--nproc_per_node', '2',
         '--master_port', '29517', '-m', 'brightvo_core.cli', 'train', '--train', sequences[0],
         '--val', sequences[1], '--out', str(tmp_path), '--height', '32', '--width', '96',
         '--batch-size', '4', '--epochs', '2', '--augment', '0', '--device', 'cpu'],
        capture_output=True, text=True, timeout=600, env=env, cwd=Path(__file__).parents[3])
    assert proc.returncode == 0, proc.stderr[-3000:]
    log = rows(tmp_path / 'metrics.csv')
    # 39 pairs over 2 ranks (the sampler pads to 40): 5 steps of 4 per rank and epoch, not 9
    assert [int(r['step']) for r in log] == [5, 10]
    load_checkpoint(tmp_path / 'best.safetensors')


def test_low_light_augmentation_darkens_both_frames_alike():
    g = torch.Generator().manual_seed(0)
    prev = torch.full((3, 16, 16), 0.6)
    cur = torch.full((3, 16, 16), 0.6)
    dark_prev, dark_cur = low_light(prev, cur, g)
    assert dark_prev.mean() < 0.45 and abs(dark_prev.mean() - dark_cur.mean()) < 0.05
    assert not torch.equal(dark_prev, dark_cur) or dark_prev.std() == 0  # noise is per frame


def test_augmentation_is_deterministic_for_a_seed(sequences):
    seq = SequencePairs.load(sequences[0], 32, 96)
    a, b = PairDataset([seq], augment=1.0, seed=3), PairDataset([seq], augment=1.0, seed=3)
    assert all(torch.equal(x, y) for x, y in zip(a[5], b[5], strict=True))
    assert a[5][0].mean() < seq.pair(5)[0].mean()


def test_sequence_specs_and_missing_poses_are_clear_errors(sequences, tmp_path):
    assert parse_sequence('/data/kitti:05') == (Path('/data/kitti'), '05')
    with pytest.raises(DatasetError, match='ROOT:SEQUENCE'):
        parse_sequence('/data/kitti')
    root, seq = parse_sequence(sequences[0])
    (root / 'poses' / f'{seq}.txt').rename(tmp_path / 'moved.txt')
    try:
        with pytest.raises(DatasetError, match='training needs ground-truth poses'):
            SequencePairs.load(sequences[0], 32, 96)
    finally:
        (tmp_path / 'moved.txt').rename(root / 'poses' / f'{seq}.txt')


def test_fine_tuning_starts_from_a_checkpoint_and_keeps_its_target_statistics(
        sequences, tmp_path):
    first, tuned = tmp_path / 'first', tmp_path / 'tuned'
    args = ['--batch-size', '8', '--augment', '0', '--lr', '1e-3', '--epochs', '2']
    assert main(['train', '--train', sequences[0], '--out', str(first), '--height', '32',
                 '--width', '96', *args]) == 0
    init = str(first / 'last.safetensors')
    # trained on the other sequence: its statistics would differ, the checkpoint's are kept
    assert main(['train', '--train', sequences[1], '--out', str(tuned), '--init', init,
                 *args]) == 0
    start, config, _ = load_checkpoint(init)
    model, tuned_config, _ = load_checkpoint(tuned / 'last.safetensors')
    assert tuned_config == config
    assert torch.equal(model.target_mean, start.target_mean)
    assert not torch.equal(model.encoder.norm.weight, start.encoder.norm.weight)  # it trained
    # on the same data, a start that knows the task begins below where the first run began
    again = tmp_path / 'again'
    assert main(['train', '--train', sequences[0], '--out', str(again), '--init', init,
                 *args]) == 0
    assert float(rows(again / 'metrics.csv')[0]['train_loss']) < float(
        rows(first / 'metrics.csv')[0]['train_loss']) - 0.1
    # architecture options that contradict the checkpoint are refused, not ignored
    assert main(['train', '--train', sequences[1], '--out', str(tmp_path / 'x'), '--init',
                 init, '--model', 'small']) == 2


def test_fine_tuning_at_a_larger_input_resamples_only_the_position_embeddings(
        sequences, tmp_path):
    first, wider = tmp_path / 'first', tmp_path / 'wider'
    args = ['--batch-size', '8', '--augment', '0', '--epochs', '1']
    assert main(['train', '--train', sequences[0], '--out', str(first), '--height', '32',
                 '--width', '96', *args]) == 0
    init = str(first / 'last.safetensors')
    # at a vanishing lr the weights stay as they start: the checkpoint's, at the new size
    assert main(['train', '--train', sequences[1], '--out', str(wider), '--init', init,
                 '--height', '48', '--width', '128', *args, '--lr', '1e-30']) == 0
    start, config, _ = load_checkpoint(init)
    model, larger, _ = load_checkpoint(wider / 'last.safetensors')
    assert larger == dataclasses.replace(config, image_height=48, image_width=128)
    before, after = start.state_dict(), model.state_dict()
    assert all(torch.allclose(before[k], after[k], rtol=0, atol=1e-20)
               for k in before if k != 'encoder.pos_embed')
    pos, old = after['encoder.pos_embed'], before['encoder.pos_embed']
    assert pos.shape == (1, 1 + 3 * 8, config.dim) and larger.grid == (3, 8)
    assert torch.allclose(pos[:, 0], old[:, 0], rtol=0, atol=1e-20)  # the class token's
    assert torch.allclose(pos, resample_positions(old, config.grid, larger.grid), atol=1e-20)
    # resampling to the grid it came from gives it back: nothing but the size changes
    assert torch.allclose(resample_positions(old, config.grid, config.grid), old, atol=1e-6)
    with torch.no_grad():
        mean, _ = model(*(torch.rand(2, 3, 48, 128) for _ in range(2)))
    assert torch.isfinite(mean).all()


def test_turning_pairs_are_drawn_turn_weight_times_as_often_and_ranks_split_a_draw():
    targets = np.zeros((1000, 6))
    targets[:100, 5] = np.radians(3.0)  # 10 % of the pairs turn 3 degrees
    ranks = [TurnWeightedSampler(targets, 4.0, seed=1, rank=r, world=2) for r in (0, 1)]
    for sampler in ranks:
        sampler.set_epoch(3)
    drawn = [list(sampler) for sampler in ranks]
    assert len(drawn[0]) == len(drawn[1]) == 500 and ranks[0].turning_fraction == 0.1
    # weight 4 on 10 %: 0.4 / (0.4 + 0.9) = 31 % of the draws turn
    both = np.array(drawn[0] + drawn[1])
    assert 0.27 < np.mean(both < 100) < 0.35
    uniform = list(TurnWeightedSampler(targets, 1.0, seed=1))
    assert 0.07 < np.mean(np.array(uniform) < 100) < 0.13
    ranks[0].set_epoch(4)
    assert list(ranks[0]) != drawn[0]  # a new epoch, a new draw


def test_a_sequence_given_twice_is_loaded_once_and_drawn_twice_as_often(sequences):
    from brightvo_core.vonet.training import _load_all
    loaded = _load_all([sequences[0], sequences[1], sequences[0]], 32, 96, 16, 'train', False)
    assert loaded[0] is loaded[2] and loaded[0] is not loaded[1]
    dataset = PairDataset(loaded)
    assert len(dataset) == 2 * len(loaded[0]) + len(loaded[1])
    prev, _, target, *_ = dataset[len(loaded[0]) + len(loaded[1])]  # the repeat's first pair
    assert torch.equal(prev, loaded[0].pair(0)[0]) and torch.equal(target, loaded[0].pair(0)[2])
