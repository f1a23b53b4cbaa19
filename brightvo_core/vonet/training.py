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
``brightvo train``: fit a BrightVONet to KITTI-layout sequences, resumable, one or many GPUs.

Per epoch: train (Gaussian NLL with the predicted log-variance, AdamW, cosine schedule with
warm-up, gradient clipping, bf16 autocast on CUDA), validate on whole held-out sequences
(loss, and t_rel / r_rel / ATE of the chained predictions), calibrate the predicted
variances on them (per axis, so that over runs of 20 pairs the summed error matches the
summed variance on data the network has not seen; ``calibrate_checkpoint`` does the same on
other drives later), then write OUT/last.pt (resume state), OUT/best.safetensors (best
validation loss), OUT/last.safetensors (the latest epoch's network: with the flow loss the
validation NLL can rise while the poses still improve, as the variances grow over-confident
before calibration) and OUT/metrics.csv. Launched under ``torchrun`` it trains with
DistributedDataParallel (NCCL on GPUs, gloo on CPUs); rank 0 alone validates and writes.
"""

import csv
import dataclasses
from dataclasses import dataclass
import io
import json
import logging
import math
import os
from pathlib import Path

from brightvo_core.errors import BrightVOError, ModelError
from brightvo_core.evaluation.report import evaluate
from brightvo_core.evaluation.trajectory import Trajectory
from brightvo_core.fileio import atomic_output, write_text_atomic
from brightvo_core.geometry import make_transform, so3_exp
from brightvo_core.vonet.checkpoint import load_checkpoint, save_checkpoint
from brightvo_core.vonet.data import PairDataset, SequencePairs, TurnWeightedSampler
from brightvo_core.vonet.flow import FlowHead
from brightvo_core.vonet.model import BrightVONet
from brightvo_core.vonet.weights import load_backbone, resample_positions
import numpy as np
import torch
import torch.distributed as dist

LOG = logging.getLogger(__name__)
METRICS_COLUMNS = ('epoch', 'step', 'lr', 'train_loss', 'train_flow_loss', 'val_loss',
                   'val_t_rel_pct', 'val_r_rel_deg_per_100m', 'val_ate_m', 'val_nees_raw')


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation settings (the paper's: AdamW, lr 1e-4, batch 12)."""

    epochs: int = 20
    batch_size: int = 12
    lr: float = 1e-4
    weight_decay: float = 0.05
    warmup_fraction: float = 0.05
    grad_clip: float = 1.0
    # normalised targets already put every axis on the same scale; >1 favours rotation,
    # whose errors grow into position errors along the whole remaining path
    rotation_weight: float = 2.0
    # beta-NLL (Seitzer et al., ICLR 2022): each axis's NLL weighted by its (detached)
    # predicted variance^beta. Plain NLL (0) lets a network park on large variances, which
    # shrinks the gradient on the mean; 0.5 keeps learning the mean at MSE-like speed
    nll_beta: float = 0.5
    augment: float = 0.5
    max_steps_per_epoch: int = 0
    # pairs over which the variances are calibrated: about the smoother's lag at 10 Hz (2 s
    # when the demo checkpoint was calibrated, 1.5 s since). A network's errors on
    # consecutive pairs are correlated (mostly a bias), so variances that fit pair by pair are
    # ~window times too small for the motion summed over the lag; a window longer than the
    # lag errs on the cautious side
    calibration_window: int = 20
    # weight of the auxiliary optical-flow loss (``vonet.flow``) on pairs with true depth; 0
    # trains on poses alone
    flow_weight: float = 0.0
    # how many times more often a turning pair (> TURN_RAD a frame) is drawn than a straight
    # one: drives turn in a few percent of their pairs, and the heading lost in those few
    # is most of a chained trajectory's error
    turn_weight: float = 1.0
    seed: int = 0
    workers: int = 0

    def __post_init__(self):
        for name in ('epochs', 'batch_size', 'calibration_window'):
            if getattr(self, name) < 1:
                raise BrightVOError(f'{name} must be >= 1, got {getattr(self, name)}')
        if self.lr <= 0 or not 0 <= self.augment <= 1 or self.flow_weight < 0:
            raise BrightVOError('lr must be > 0, augment in [0, 1] and flow_weight >= 0')
        if self.turn_weight < 1:
            raise BrightVOError(f'turn_weight must be >= 1, got {self.turn_weight}')


def target_statistics(targets):
    """
    Return the per-axis mean and a per-group scale (translation, rotation) of the targets.

    One scale per group, not per axis: a car's vertical motion, pitch and roll vary by a
    fraction of a millimetre per frame, and scaling them up to unit variance would make their
    noise weigh as much as the forward motion and the yaw that matter.
    """
    std = targets.std(axis=0)
    scale = np.concatenate([np.full(3, np.sqrt(np.mean(std[:3] ** 2))),
                            np.full(3, np.sqrt(np.mean(std[3:] ** 2)))])
    return targets.mean(axis=0), scale


def gaussian_nll(mean, log_var, target, rotation_weight, beta=0.0):
    """Per-axis Gaussian negative log-likelihood (up to a constant), rotation axes weighted."""
    per_axis = 0.5 * (torch.exp(-log_var) * (mean - target) ** 2 + log_var)
    if beta:
        per_axis = per_axis * torch.exp(beta * log_var.detach())
    weights = per_axis.new_tensor([1.0, 1.0, 1.0] + [rotation_weight] * 3)
    return (per_axis * weights).sum(dim=1).mean() / weights.sum()


class _TrainingNet(torch.nn.Module):
    """
    The network with its training-only flow head: pair -> (pose mean, log variance, flow).

    One module, so that DistributedDataParallel sees (and synchronises) both; only
    ``model`` is saved as the checkpoint. Without flow (``flow_head`` None) the flow is None:
    DistributedDataParallel refuses parameters that no loss uses.
    """

    def __init__(self, model, flow):
        super().__init__()
        self.model = model
        self.flow_head = FlowHead(model.config.dim, model.config.grid) if flow else None

    def forward(self, previous, current):
        tokens = self.model.encode(previous, current)
        mean, log_var = self.model.decoder(tokens[:, 0])
        if self.flow_head is None:
            return mean, log_var, None
        # late fusion: the previous frame's tokens come first, and attend to the current's
        rows, cols = self.flow_head.grid
        return mean, log_var, self.flow_head(tokens[:, 1:1 + rows * cols])


def flow_scale(sequences):
    """
    Spread (RMS, pixels) of the valid flow targets, at least 1; 1 where no sequence has depth.

    The floor: drives that only stand (a short one from rest) have no flow at all, and the
    loss divides the targets by this (it was nan at the first step).
    """
    flows = [seq.flow.float().permute(0, 2, 3, 1)[seq.flow_valid] for seq in sequences
             if seq.flow is not None]
    flows = torch.cat(flows) if flows else torch.zeros(0, 2)
    return max(float(flows.square().mean().sqrt()), 1.0) if len(flows) else 1.0


class _Distributed:
    """Rank / world size from torchrun's environment; a single process otherwise."""

    def __init__(self, device):
        self.world = int(os.environ.get('WORLD_SIZE', '1'))
        self.rank = int(os.environ.get('RANK', '0'))
        if self.world > 1 and not dist.is_initialized():
            dist.init_process_group('nccl' if device.type == 'cuda' else 'gloo')
        self.main = self.rank == 0

    def barrier(self):
        if self.world > 1:
            dist.barrier()

    def close(self):
        if self.world > 1 and dist.is_initialized():
            dist.destroy_process_group()


def train(model_config, train_specs, val_specs, out_dir, config=TrainConfig(),
          pretrained=None, resume=False, device=None, progress=True, init=None):
    """
    Train and return the best validation loss; see the module docstring for the outputs.

    ``pretrained`` loads backbone weights (a ViT) into the encoder; ``init`` starts from a
    whole brightvo checkpoint of the same architecture (fine-tuning: a longer or different
    schedule on top of an earlier run), keeping its target statistics.
    """
    out_dir = Path(out_dir)
    device = torch.device(device or ('cuda' if torch.cuda.is_available() else 'cpu'))
    ddp = _Distributed(device)
    if device.type == 'cuda' and ddp.world > 1:
        device = torch.device('cuda', int(os.environ.get('LOCAL_RANK', '0')))
        torch.cuda.set_device(device)
    try:
        return _train(model_config, train_specs, val_specs, out_dir, config,
                      (pretrained, init), resume, device, ddp, progress)
    finally:
        ddp.close()


def _train(model_config, train_specs, val_specs, out_dir, config, start, resume, device,
           ddp, progress):
    state_path = out_dir / 'last.pt'
    if state_path.exists() and not resume:
        raise BrightVOError(f'{out_dir}: holds a training run (last.pt); pass --resume to '
                            'continue it or choose another --out')
    torch.manual_seed(config.seed)
    height, width = model_config.image_height, model_config.image_width
    train_set = PairDataset(_load_all(train_specs, height, width, model_config.patch,
                                      'train', progress and ddp.main),
                            augment=config.augment, seed=config.seed)
    val_seqs = _load_all(val_specs, height, width, model_config.patch, 'val',
                         progress and ddp.main)
    if len(train_set) == 0:
        raise BrightVOError('no training pairs (each sequence needs two frames or more)')
    model = _initial_model(model_config, train_set, *start, log=ddp.main)
    trainee = _TrainingNet(model, flow=config.flow_weight > 0)
    if trainee.flow_head is not None:
        trainee.flow_head.scale.fill_(flow_scale(train_set.sequences))
    trainee.to(device)
    loader, sampler = _loader(train_set, config, ddp)
    steps_per_epoch = len(loader) if not config.max_steps_per_epoch else min(
        len(loader), config.max_steps_per_epoch)
    optimizer = torch.optim.AdamW(trainee.parameters(), lr=config.lr,
                                  weight_decay=config.weight_decay)
    scheduler = _cosine(optimizer, steps_per_epoch * config.epochs, config.warmup_fraction)
    start_epoch, best, rows = 0, math.inf, []
    if resume and state_path.exists():
        start_epoch, best, rows = _restore(state_path, trainee, optimizer, scheduler,
                                           model_config)
    net = trainee
    if ddp.world > 1:
        net = torch.nn.parallel.DistributedDataParallel(
            trainee, device_ids=[device.index] if device.type == 'cuda' else None)
    for epoch in range(start_epoch, config.epochs):
        train_set.epoch = epoch
        if sampler is not None:
            sampler.set_epoch(epoch)
        loss, flow_loss = _train_epoch(
            net, loader, optimizer, scheduler, config, device, steps_per_epoch,
            f'epoch {epoch + 1}/{config.epochs}', progress and ddp.main)
        if ddp.main:
            row = _validate(model, val_seqs, config, device)
            row.update(epoch=epoch + 1, step=scheduler.last_epoch,
                       lr=scheduler.get_last_lr()[0], train_loss=loss,
                       train_flow_loss=flow_loss)
            rows.append(row)
            val = row['val_loss'] if val_seqs else loss
            info = _info(train_specs, val_specs, config, row)
            if val < best:
                best = val
                save_checkpoint(out_dir / 'best.safetensors', model, info)
            save_checkpoint(out_dir / 'last.safetensors', model, info)
            _save_state(state_path, trainee, optimizer, scheduler, epoch + 1, best, rows)
            _write_metrics(out_dir / 'metrics.csv', rows)
            LOG.info('epoch %d: train %.4f val %s', epoch + 1, loss, row['val_loss'])
        ddp.barrier()
    return best


def _initial_model(model_config, train_set, pretrained, init, log):
    """Return the network to train: fresh, on pretrained backbone weights, or a checkpoint's."""
    if init:
        if pretrained:
            raise BrightVOError('--init and --pretrained both give starting weights; pass one')
        model, config, _ = load_checkpoint(init)
        if dataclasses.replace(config, image_height=model_config.image_height,
                               image_width=model_config.image_width) != model_config:
            raise ModelError(f'{init}: is a {config.size} {config.fusion} network; fine-tune '
                             'it with the same model options (only the input size may change)')
        if config != model_config:
            model = _at_input_size(model, model_config, init, log)
        return model  # with its own target statistics: the head's outputs are in their units
    model = BrightVONet(model_config)
    if pretrained:
        report = load_backbone(model, pretrained)
        if log:
            LOG.info(report.summary())
    model.set_target_statistics(*target_statistics(train_set.targets()))
    return model


def _at_input_size(model, model_config, init, log):
    """
    Return ``model``'s weights in a network of ``model_config``'s input size.

    Only the position embeddings depend on the size (the patches, attention and heads do
    not), so they are resampled to the new patch grid: a larger input for a network that
    sees too few rows of a dark image starts from what it learnt, not from scratch.
    """
    resized = BrightVONet(model_config)
    state = model.state_dict()
    state['encoder.pos_embed'] = resample_positions(
        state['encoder.pos_embed'], model.config.grid, model_config.grid)
    resized.load_state_dict(state)
    if log:
        LOG.info('%s: %dx%d -> %dx%d input, position embeddings resampled %s -> %s', init,
                 model.config.image_height, model.config.image_width,
                 model_config.image_height, model_config.image_width, model.config.grid,
                 model_config.grid)
    return resized.eval()


def _load_all(specs, height, width, patch, label, show):
    """
    Load each distinct sequence once; a spec given N times appears N times in the list.

    Repeating a sequence is how a run weighs it (the conditions a network is weakest in,
    say): its pairs are drawn N times as often, without N copies of its frames in memory.
    """
    from tqdm import tqdm
    loaded = {spec: SequencePairs.load(spec, height, width, patch=patch)
              for spec in tqdm(dict.fromkeys(map(str, specs)), desc=f'load {label}',
                               unit='sequence', disable=not show)}
    return [loaded[str(spec)] for spec in specs]


def _loader(dataset, config, ddp):
    sampler = None
    if config.turn_weight > 1:
        sampler = TurnWeightedSampler(dataset.targets(), config.turn_weight, config.seed,
                                      ddp.rank, ddp.world)
        if ddp.main:
            LOG.info('%.1f %% of the pairs turn; they are drawn %gx as often',
                     100 * sampler.turning_fraction, config.turn_weight)
    elif ddp.world > 1:
        sampler = torch.utils.data.distributed.DistributedSampler(
            dataset, num_replicas=ddp.world, rank=ddp.rank, shuffle=True, seed=config.seed)
    generator = torch.Generator().manual_seed(config.seed)
    loader = torch.utils.data.DataLoader(
        dataset, batch_size=config.batch_size, shuffle=sampler is None, sampler=sampler,
        drop_last=len(dataset) >= config.batch_size * ddp.world, num_workers=config.workers,
        generator=generator)
    return loader, sampler


def _cosine(optimizer, total_steps, warmup_fraction):
    warmup = max(1, int(total_steps * warmup_fraction))

    def factor(step):
        if step < warmup:
            return (step + 1) / warmup
        progress = (step - warmup) / max(1, total_steps - warmup)
        return 0.5 * (1.0 + math.cos(math.pi * min(1.0, progress)))
    return torch.optim.lr_scheduler.LambdaLR(optimizer, factor)


def _autocast(device):
    # bf16 where the hardware does it well (GPUs); on the CPU small models train faster in fp32
    return torch.autocast(device.type, dtype=torch.bfloat16, enabled=device.type == 'cuda')


def _train_epoch(net, loader, optimizer, scheduler, config, device, steps, label, show):
    """Train one epoch; return the mean pose loss and the mean flow loss (nan without)."""
    from tqdm import tqdm
    net.train()
    totals, count = np.zeros(2), 0
    with tqdm(total=steps, desc=label, unit='step', disable=not show) as bar:
        for step, batch in enumerate(loader):
            if step >= steps:
                break
            pose_loss, flow_loss = _losses(net, batch, config, device)
            loss = pose_loss + config.flow_weight * flow_loss
            if not torch.isfinite(loss):
                raise ModelError(f'{label}: the loss became {loss.item()} at step {step}')
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(net.parameters(), config.grad_clip)
            optimizer.step()
            scheduler.step()
            totals, count = totals + [pose_loss.item(), flow_loss.item()], count + 1
            bar.set_postfix(loss=f'{totals[0] / count:.4f}', flow=f'{totals[1] / count:.3f}')
            bar.update(1)
    pose, flow = (float(t) / max(count, 1) for t in totals)  # floats: last.pt holds no numpy
    return pose, flow if config.flow_weight else math.nan


def _losses(net, batch, config, device):
    """Pose NLL and flow L1 (0 without the flow head) of one batch."""
    trainee = net.module if hasattr(net, 'module') else net
    model, flow_head = trainee.model, trainee.flow_head
    prev, cur, target, flow, valid = (x.to(device) for x in batch)
    target = (target - model.target_mean) / model.target_std
    with _autocast(device):
        mean, log_var, predicted_flow = net(prev, cur)
    pose_loss = gaussian_nll(mean.float(), log_var.float(), target, config.rotation_weight,
                             config.nll_beta)
    if flow_head is None:
        return pose_loss, pose_loss.new_zeros(())
    return pose_loss, flow_head.loss(predicted_flow.float(), flow, valid)


@torch.no_grad()
def sequence_figures(model, seq, config=TrainConfig(), device='cpu'):
    """
    Return the validation figures of one sequence (loss, t_rel, r_rel, ATE, NEES, pairs).

    The network's relative poses are chained from the first ground-truth frame (no IMU, no
    smoother): what the front end alone is worth. Loss is the plain Gaussian NLL per pair;
    t_rel in %, r_rel in deg/100 m, ATE in m after SE(3) alignment; ``poses`` the chained
    T_world_cam (N, 4, 4), from the first true pose's frame. ``error_ratio`` is, per
    axis, the mean over runs of ``config.calibration_window`` consecutive pairs of (summed
    error)^2 / (summed predicted variance), before calibration: what
    ``calibrate_variances`` takes. ``nees`` is the same 6-dof figure with the model's
    calibrated variances (6 when they are right).
    """
    was_training = model.training
    model.eval()
    loss, poses, errors, variances = 0.0, [np.eye(4)], [], []
    device = torch.device(device)
    for start in range(0, len(seq), 32):
        idx = range(start, min(start + 32, len(seq)))
        prev = torch.stack([seq.pair(i)[0] for i in idx]).to(device)
        cur = torch.stack([seq.pair(i)[1] for i in idx]).to(device)
        target = torch.as_tensor(seq.targets[list(idx)], dtype=torch.float32, device=device)
        with _autocast(device):
            mean, log_var = model(prev, cur)
        mean, log_var = mean.float(), log_var.float()
        norm = (target - model.target_mean) / model.target_std
        loss += gaussian_nll(mean, log_var, norm, config.rotation_weight).item() * len(idx)
        errors.append((mean - norm).cpu().numpy())
        variances.append(torch.exp(log_var).cpu().numpy())
        pose, _ = model.denormalise(mean, log_var)
        for p in pose.cpu().numpy().astype(np.float64):
            poses.append(poses[-1] @ make_transform(so3_exp(p[3:]), p[:3]))
    model.train(was_training)
    summary = evaluate(Trajectory(np.array(poses), seq.stamps_ns),
                       Trajectory(seq.poses, seq.stamps_ns))
    ratio, runs = _windowed_error_ratio(np.concatenate(errors), np.concatenate(variances),
                                        config.calibration_window)
    return {'loss': loss / len(seq), 't_rel_pct': summary['kitti_t_rel_pct'],
            'r_rel_deg_per_100m': summary['kitti_r_rel_deg_per_100m'],
            'ate_m': summary['ate_rmse_m'], 'error_ratio': ratio, 'runs': runs,
            'nees': float(np.sum(ratio / model.variance_scale.cpu().numpy())), 'pairs': len(seq),
            'poses': np.array(poses)}


def _windowed_error_ratio(errors, variances, window):
    """Per axis: mean of (error summed over a run)^2 / (variance summed), and the run count."""
    window = min(window, len(errors))
    runs = len(errors) // window
    e = errors[:runs * window].reshape(runs, window, 6).sum(axis=1)
    v = variances[:runs * window].reshape(runs, window, 6).sum(axis=1)
    return (e ** 2 / v).mean(axis=0), runs


def calibrate(model, sequences, config=TrainConfig(), device='cpu'):
    """
    Fit the model's variance factors on held-out sequences; return their figures.

    Each sequence's figures are computed with the factors reset to 1 (``nees`` then shows the
    raw miscalibration); afterwards the pooled error ratio is 1 per axis.
    """
    model.calibrate_variances(torch.ones(6))
    figures = [sequence_figures(model, seq, config, device) for seq in sequences]
    runs = sum(f['runs'] for f in figures)
    model.calibrate_variances(sum(f['error_ratio'] * f['runs'] for f in figures) / runs)
    return figures


def calibrate_checkpoint(path, val_specs, out, config=TrainConfig(), dtype=torch.float32):
    """
    Write a copy of checkpoint ``path`` to ``out`` with variances calibrated on ``val_specs``.

    Returns the per-sequence figures, measured before calibration. ``dtype=torch.float16``
    halves the file (the packaged demo checkpoint).
    """
    model, model_config, info = load_checkpoint(path)
    sequences = [SequencePairs.load(s, model_config.image_height, model_config.image_width)
                 for s in val_specs]
    if not sequences:
        raise BrightVOError('calibration needs held-out sequences (--val)')
    figures = calibrate(model, sequences, config)
    info = dict(info, calibration={'val': list(map(str, val_specs)),
                                   'window_pairs': config.calibration_window,
                                   'variance_scale': model.variance_scale.tolist()})
    save_checkpoint(out, model, info, dtype)
    return figures


def _validate(model, sequences, config, device):
    """
    Score the held-out sequences and calibrate the model's variances on them.

    Loss over every pair, KITTI figures of the chained poses, and the per-axis variance
    factors (see ``calibrate``); ``val_nees_raw`` is the 6-dof NEES before calibration.
    """
    row = dict.fromkeys(METRICS_COLUMNS, math.nan)
    if not sequences:
        return row
    figures = calibrate(model, sequences, config, device)
    pairs = sum(f['pairs'] for f in figures)
    runs = sum(f['runs'] for f in figures)
    row.update(val_loss=sum(f['loss'] * f['pairs'] for f in figures) / pairs,
               val_nees_raw=float(sum(f['nees'] * f['runs'] for f in figures) / runs),
               variance_scale=model.variance_scale.tolist(),
               val_t_rel_pct=_mean([f['t_rel_pct'] for f in figures]),
               val_r_rel_deg_per_100m=_mean([f['r_rel_deg_per_100m'] for f in figures]),
               val_ate_m=_mean([f['ate_m'] for f in figures]))
    return row


def _mean(values):
    values = [v for v in values if v == v]
    return float(np.mean(values)) if values else math.nan


def _info(train_specs, val_specs, config, row):
    return {'train': list(map(str, train_specs)), 'val': list(map(str, val_specs)),
            'train_config': dataclasses.asdict(config), 'epoch': row['epoch'],
            'validation': {k: row[k] for k in METRICS_COLUMNS if k.startswith('val')},
            'variance_scale': row.get('variance_scale')}


def _save_state(path, trainee, optimizer, scheduler, epoch, best, rows):
    state = {'model': trainee.model.state_dict(), 'optimizer': optimizer.state_dict(),
             'scheduler': scheduler.state_dict(), 'epoch': epoch, 'best': best,
             'config': trainee.model.config.to_json(), 'rows': json.dumps(rows)}
    if trainee.flow_head is not None:
        state['flow_head'] = trainee.flow_head.state_dict()
    buffer = io.BytesIO()
    torch.save(state, buffer)
    with atomic_output(path) as tmp:
        tmp.write_bytes(buffer.getvalue())


def _restore(path, trainee, optimizer, scheduler, model_config):
    state = torch.load(path, map_location='cpu', weights_only=True)
    if state['config'] != model_config.to_json():
        raise ModelError(f'{path}: was trained with another architecture ({state["config"]}); '
                         'resume with the same model options')
    trainee.model.load_state_dict(state['model'])
    if ('flow_head' in state) != (trainee.flow_head is not None):
        raise ModelError(f'{path}: was trained {"with" if "flow_head" in state else "without"} '
                         'the flow loss; resume with the same --flow-weight')
    if trainee.flow_head is not None:
        trainee.flow_head.load_state_dict(state['flow_head'])
    optimizer.load_state_dict(state['optimizer'])
    scheduler.load_state_dict(state['scheduler'])
    LOG.info('resuming %s after epoch %d', path, state['epoch'])
    return state['epoch'], state['best'], json.loads(state['rows'])


def _write_metrics(path, rows):
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=METRICS_COLUMNS, extrasaction='ignore')
    writer.writeheader()
    writer.writerows(rows)
    write_text_atomic(path, buffer.getvalue())
