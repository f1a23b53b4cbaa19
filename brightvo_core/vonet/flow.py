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
Optical flow of a frame pair as an auxiliary training target, and the head that predicts it.

A pose regressor trained on poses alone gets one 6-number signal per pair and must discover
correspondence on its own; with a few thousand pairs it mostly learns the dataset's motion
prior. Where the true depth is known (the simulator writes it: ``brightvo simulate
--depth``), the flow of every pixel follows exactly from the depth and the true motion, and
asking each patch token for the flow of its patch teaches the encoder to match the two frames:
dense supervision, hundreds of targets per pair. The head is used in training only; the model
that is saved and run is the paper's network, unchanged.

Flow is in pixels of the model's input, averaged over cells of ``patch // CELLS_PER_PATCH``
pixels (4 x 4 cells per patch), from the previous frame to the current one.
"""

from brightvo_core.geometry import invert_transform, relative_transform
import cv2
import numpy as np
import torch
from torch import nn

CELLS_PER_PATCH = 4  # flow cells along each side of a patch
MIN_VALID_FRACTION = 0.5  # a cell needs depth on half its pixels to be a target
MIN_DEPTH_M = 0.5  # points closer than this to the current camera are not projected


def cell_grid(height, width, patch):
    """(rows, cols) of flow cells for a model input of (height, width)."""
    cell = patch // CELLS_PER_PATCH
    return height // cell, width // cell


def pair_flow(depth_m, K, T_prev_cur, size, cells):
    """
    Return the flow (2, rows, cols) and validity (rows, cols) of one pair at input ``size``.

    ``depth_m`` (h, w) is the previous frame's depth (0 = none) in the camera of intrinsics
    ``K`` at its own resolution; ``T_prev_cur`` the true motion; ``size`` the model's (height,
    width) and ``cells`` the cell grid's (rows, cols).
    """
    h, w = depth_m.shape
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    # the renderer's rays go through pixel centres, (u + 0.5 - cx) / fx
    x = (u + 0.5 - K[0, 2]) / K[0, 0] * depth_m
    y = (v + 0.5 - K[1, 2]) / K[1, 1] * depth_m
    points = np.stack([x, y, depth_m], axis=-1).reshape(-1, 3)
    T_cur_prev = invert_transform(T_prev_cur)
    moved = points @ T_cur_prev[:3, :3].T + T_cur_prev[:3, 3]
    z = moved[:, 2].reshape(h, w)
    valid = (depth_m > 0) & (z > MIN_DEPTH_M)
    safe_z = np.where(valid, z, 1.0)
    u2 = K[0, 0] * moved[:, 0].reshape(h, w) / safe_z + K[0, 2] - 0.5
    v2 = K[1, 1] * moved[:, 1].reshape(h, w) / safe_z + K[1, 2] - 0.5
    height, width = size
    flow = np.stack([(u2 - u) * width / w, (v2 - v) * height / h])
    return _pool(flow, valid, cells)


def _pool(flow, valid, cells):
    """Average the flow over each cell's valid pixels (area-weighted, as INTER_AREA does)."""
    rows, cols = cells
    weight = valid.astype(np.float32)
    share = cv2.resize(weight, (cols, rows), interpolation=cv2.INTER_AREA)
    pooled = [cv2.resize((f * weight).astype(np.float32), (cols, rows),
                         interpolation=cv2.INTER_AREA) for f in flow]
    ok = share >= MIN_VALID_FRACTION
    out = np.stack([np.where(ok, p / np.maximum(share, 1e-6), 0.0) for p in pooled])
    return out.astype(np.float32), ok


def sequence_flow(depths, poses, K, size, patch):
    """
    Return the flow targets of all consecutive pairs: (N-1, 2, rows, cols) float16, validity.

    ``depths`` yields each frame's depth map in m (all but the last are used); ``poses`` are
    the frames' true T_world_cam.
    """
    cells = cell_grid(*size, patch)
    flows, valids = [], []
    for depth, a, b in zip(depths, poses[:-1], poses[1:], strict=False):
        flow, valid = pair_flow(depth, K, relative_transform(a, b), size, cells)
        flows.append(flow)
        valids.append(valid)
    return (torch.from_numpy(np.stack(flows)).to(torch.float16),
            torch.from_numpy(np.stack(valids)))


class FlowHead(nn.Module):
    """
    Patch tokens -> flow of the patch's 4 x 4 cells (a linear layer: the encoder must do it).

    Outputs are in units of ``scale`` pixels (the training set's flow spread, set once), so
    the loss weighs the same on any input size.
    """

    def __init__(self, dim, grid):
        super().__init__()
        self.grid = grid
        self.cells = CELLS_PER_PATCH
        self.proj = nn.Linear(dim, 2 * self.cells ** 2)
        self.register_buffer('scale', torch.ones(()))

    def forward(self, patch_tokens):
        """(B, rows * cols, dim) -> (B, 2, rows * 4, cols * 4) in pixels / ``scale``."""
        rows, cols = self.grid
        c = self.cells
        x = self.proj(patch_tokens.float()).view(-1, rows, cols, 2, c, c)
        return x.permute(0, 3, 1, 4, 2, 5).reshape(-1, 2, rows * c, cols * c)

    def loss(self, predicted, flow, valid):
        """Mean L1 error over the valid cells, in units of ``scale`` (0 when none is valid)."""
        error = (predicted - flow.float() / self.scale).abs().sum(dim=1)
        mask = valid.float()
        return (error * mask).sum() / mask.sum().clamp_min(1.0)
