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
Training data: frame pairs of KITTI-layout sequences with their true relative camera motion.

A sequence is ``ROOT:SEQUENCE`` (KITTI odometry, KiC4R and simulator output share the layout:
ROOT/sequences/SEQ/image_0, times.txt, and ROOT/poses/SEQ.txt with camera-0 poses). Frames are
resized to the model's input once and kept as uint8, so an epoch reads no files. Where the
sequence has true depth (``depth_0/``, KITTI-depth PNGs: ``brightvo simulate --depth``), each
pair also carries its optical flow, the auxiliary target of ``vonet.flow``.
"""

from dataclasses import dataclass
import itertools
import math
from pathlib import Path

from brightvo_core.datasets.kitti import KittiSequence, read_depth_png
from brightvo_core.errors import DatasetError
from brightvo_core.evaluation.trajectory import read_kitti
from brightvo_core.geometry import relative_transform, so3_log
from brightvo_core.vonet.flow import cell_grid, sequence_flow
from brightvo_core.vonet.predictor import image_to_tensor
import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812 (the conventional name)


def parse_sequence(spec):
    """'ROOT:SEQ' -> (Path, 'SEQ'); the sequence id is the text after the last colon."""
    root, sep, sequence = str(spec).rpartition(':')
    if not sep or not root or not sequence:
        raise DatasetError(f'{spec!r}: expected ROOT:SEQUENCE (e.g. data/kitti:00)')
    return Path(root), sequence


def pose_targets(poses):
    """Camera poses T_world_cam (N, 4, 4) -> (N-1, 6) [t, rotation vector] of T_cprev_ccur."""
    rel = [relative_transform(a, b) for a, b in itertools.pairwise(poses)]
    return np.array([np.concatenate([T[:3, 3], so3_log(T[:3, :3])]) for T in rel])


@dataclass
class SequencePairs:
    """All consecutive pairs of one sequence, frames preprocessed to (height, width)."""

    name: str
    frames: torch.Tensor       # (N, 3, H, W) uint8
    stamps_ns: np.ndarray      # (N,)
    poses: np.ndarray          # (N, 4, 4) T_world_cam of the ground truth
    targets: np.ndarray        # (N-1, 6)
    flow: torch.Tensor = None  # (N-1, 2, rows, cols) float16 pixels, where depth is known
    flow_valid: torch.Tensor = None  # (N-1, rows, cols) bool
    patch: int = 16  # the model's patch size, which sets the flow cells

    @classmethod
    def load(cls, spec, height, width, progress=None, patch=16):
        root, sequence = parse_sequence(spec)
        seq = KittiSequence(root, sequence, camera=0)
        pose_file = root / 'poses' / f'{sequence}.txt'
        if not pose_file.exists():
            raise DatasetError(f'{pose_file}: training needs ground-truth poses')
        poses = read_kitti(pose_file).poses
        if len(poses) != len(seq):
            raise DatasetError(f'{pose_file}: {len(poses)} poses for {len(seq)} frames')
        frames = []
        for i, (left, _) in enumerate(seq.frames()):
            frames.append((image_to_tensor(left.image, height, width)[0] * 255).round().to(
                torch.uint8))
            if progress:
                progress(i + 1)
        poses = np.asarray(poses)
        flow = _flow(seq, poses, (height, width), patch)
        return cls(str(spec), torch.stack(frames), np.asarray(seq.stamps_ns), poses,
                   pose_targets(poses), *(flow or (None, None)), patch)

    def __len__(self):
        return len(self.targets)

    def pair(self, i):
        """Frames i, i+1 as floats in [0, 1] and the target of their motion."""
        return (self.frames[i].float() / 255, self.frames[i + 1].float() / 255,
                torch.as_tensor(self.targets[i], dtype=torch.float32))

    def pair_flow(self, i):
        """Pair i's flow target and validity (all invalid where the sequence has no depth)."""
        if self.flow is not None:
            return self.flow[i].float(), self.flow_valid[i]
        rows, cols = cell_grid(*self.frames.shape[-2:], self.patch)
        return torch.zeros(2, rows, cols), torch.zeros(rows, cols, dtype=torch.bool)


def _flow(seq, poses, size, patch):
    """Return the flow targets from the sequence's depth_0/ maps, or None when it has none."""
    depth_dir = seq.dir / 'depth_0'
    if not depth_dir.is_dir():
        return None
    paths = sorted(depth_dir.glob('*.png'))
    if len(paths) != len(seq):
        raise DatasetError(f'{depth_dir}: {len(paths)} depth maps for {len(seq)} frames')
    return sequence_flow(map(read_depth_png, paths), poses, seq.intrinsics.K, size, patch)


class PairDataset(torch.utils.data.Dataset):
    """The pairs of several sequences, optionally with low-light augmentation."""

    def __init__(self, sequences, augment=0.0, seed=0):
        self.sequences = list(sequences)
        self.index = [(s, i) for s, seq in enumerate(self.sequences) for i in range(len(seq))]
        self.augment = float(augment)
        self.seed = seed
        self.epoch = 0

    def __len__(self):
        return len(self.index)

    def __getitem__(self, k):
        s, i = self.index[k]
        prev, cur, target = self.sequences[s].pair(i)
        generator = torch.Generator().manual_seed(hash((self.seed, self.epoch, k)) % 2**63)
        if self.augment > 0 and torch.rand((), generator=generator) < self.augment:
            prev, cur = low_light(prev, cur, generator)
        return (prev, cur, target, *self.sequences[s].pair_flow(i))

    def targets(self):
        return np.concatenate([seq.targets for seq in self.sequences])


# a pair "turns" above 1 degree: at 10 Hz that is 10 deg/s, a car taking a corner
TURN_RAD = math.radians(1.0)


class TurnWeightedSampler(torch.utils.data.Sampler):
    """
    Draw pairs with replacement, turning ones ``turn_weight`` times as often as straight ones.

    Each of ``world`` processes takes every world-th index of one shared draw (seeded by the
    epoch), so under DDP the processes see disjoint parts of the same epoch, as with
    ``DistributedSampler``.
    """

    def __init__(self, targets, turn_weight, seed=0, rank=0, world=1):
        turning = np.linalg.norm(np.asarray(targets)[:, 3:], axis=1) > TURN_RAD
        self.weights = torch.as_tensor(np.where(turning, turn_weight, 1.0))
        self.turning_fraction = float(turning.mean()) if len(turning) else 0.0
        self.seed, self.rank, self.world, self.epoch = seed, rank, world, 0
        self.count = math.ceil(len(self.weights) / world)

    def set_epoch(self, epoch):
        self.epoch = epoch

    def __len__(self):
        return self.count

    def __iter__(self):
        generator = torch.Generator().manual_seed(self.seed * 100003 + self.epoch)
        draw = torch.multinomial(self.weights, self.count * self.world, replacement=True,
                                 generator=generator)
        return iter(draw[self.rank::self.world].tolist())


def low_light(prev, cur, generator):
    """
    Make a day pair look like a night pair: exposure, gamma, blur, shot + read noise.

    One exposure and gamma for both frames (the scene's light does not change in 0.1 s),
    independent noise per frame, as a real sensor gives.
    """
    def uniform(lo, hi):
        return lo + (hi - lo) * float(torch.rand((), generator=generator))

    exposure = math.exp(uniform(math.log(0.03), math.log(0.7)))
    gamma = uniform(1.0, 2.2)
    blur = uniform(0.0, 1.5)
    shot, read = uniform(0.0, 0.02), uniform(0.0, 0.02)
    out = []
    for image in (prev, cur):
        image = exposure * image.clamp(0, 1) ** gamma
        if blur > 0.3:
            image = _gaussian_blur(image, blur)
        noise = torch.randn(image.shape, generator=generator)
        image = image + noise * torch.sqrt(shot * image + read ** 2)
        out.append(image.clamp(0.0, 1.0))
    return out


def _gaussian_blur(image, sigma):
    radius = max(1, math.ceil(2.5 * sigma))
    x = torch.arange(-radius, radius + 1, dtype=torch.float32)
    kernel = torch.exp(-0.5 * (x / sigma) ** 2)
    kernel = kernel / kernel.sum()
    c = image.shape[0]
    image = image.unsqueeze(0)
    image = F.conv2d(F.pad(image, (radius, radius, 0, 0), mode='replicate'),
                     kernel.view(1, 1, 1, -1).expand(c, 1, 1, -1), groups=c)
    image = F.conv2d(F.pad(image, (0, 0, radius, radius), mode='replicate'),
                     kernel.view(1, 1, -1, 1).expand(c, 1, -1, 1), groups=c)
    return image[0]
