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
A street world built around a drive: road, lane markings, sidewalks, facades, street lights.

The world is 2.5-D, which is what a street mostly is: a textured ground plane and vertical
building facades standing along both sides of the road, plus sky. The road follows the drive's
path; facades are wall segments offset from it. Everything is procedural and seeded.
"""

from dataclasses import dataclass

import cv2
import numpy as np

GROUND_RES_M = 0.1  # ground texture: 10 cm per texel
ROAD_HALF_WIDTH_M = 4.0
SIDEWALK_M = 3.0
FACADE_OFFSET_M = ROAD_HALF_WIDTH_M + SIDEWALK_M + 1.0
LIGHT_SPACING_M = 25.0
LIGHT_HEIGHT_M = 6.0


@dataclass(frozen=True)
class Facades:
    """Wall segments (2-D, top view) with their texture coordinate, building and height."""

    start: np.ndarray  # (N, 2) segment start points
    end: np.ndarray  # (N, 2) segment end points
    u0_m: np.ndarray  # (N,) facade texture coordinate (m along the street) at start
    height_m: np.ndarray  # (N,) building height
    albedo: np.ndarray  # (N,) base brightness of the building


@dataclass(frozen=True)
class World:
    """Everything the renderer needs; built once per sequence."""

    ground: np.ndarray  # float32 albedo map, row = y, col = x
    ground_origin_xy: np.ndarray  # world x, y of texel (0, 0)
    facades: Facades
    facade_texture: np.ndarray  # float32 (H, W) albedo, H covers 0..tex_height_m
    facade_texel_m: float
    lights_xyz: np.ndarray  # (L, 3) street light positions


def fractal_noise(rng, shape, octaves=5, persistence=0.55):
    """Smooth value noise summed over octaves, scaled to [0, 1] (textures)."""
    total = np.zeros(shape, np.float32)
    amplitude, weight = 1.0, 0.0
    for octave in range(octaves):
        cells = (max(2, shape[0] >> (octaves - octave)), max(2, shape[1] >> (octaves - octave)))
        layer = rng.random(cells).astype(np.float32)
        total += amplitude * cv2.resize(layer, (shape[1], shape[0]),
                                        interpolation=cv2.INTER_CUBIC)
        weight += amplitude
        amplitude *= persistence
    total /= weight
    return (total - total.min()) / max(float(np.ptp(total)), 1e-6)


def _path_xy(motion, step_m=1.0):
    t = np.linspace(0.0, motion.duration_s, int(motion.duration_s * 50) + 1)
    xy = motion.sample(t).T_world_body[:, :2, 3]
    keep = [0]
    for i in range(1, len(xy)):
        if np.linalg.norm(xy[i] - xy[keep[-1]]) >= step_m:
            keep.append(i)
    if len(keep) < 2:  # a drive that never moves: give it a straight street ahead
        heading = motion.sample([0.0]).T_world_body[0, :2, 0]
        return xy[0] + np.outer(np.arange(-50.0, 51.0, step_m), heading)
    return xy[keep]


def _extend(path, length_m=120.0):
    """Continue the street straight beyond both ends, so the camera never sees its edge."""
    def ahead(a, b):
        d = (b - a) / max(np.linalg.norm(b - a), 1e-9)
        return b + np.outer(np.arange(1.0, length_m, 1.0), d)

    return np.vstack([ahead(path[1], path[0])[::-1], path, ahead(path[-2], path[-1])])


def _normals(path):
    tangent = np.gradient(path, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1, keepdims=True), 1e-9)
    return np.stack([-tangent[:, 1], tangent[:, 0]], axis=1)


def _ground_map(rng, path, normals, dash_phase):
    margin = FACADE_OFFSET_M + 20.0
    lo = path.min(axis=0) - margin
    hi = path.max(axis=0) + margin
    size = np.ceil((hi - lo) / GROUND_RES_M).astype(int) + 1
    ground = 0.30 + 0.25 * fractal_noise(rng, (size[1], size[0]), octaves=7)  # soil, gravel

    def px(points):
        return np.round((points - lo) / GROUND_RES_M * 16).astype(np.int32)  # 4 fractional bits

    def stroke(points, width_m, value):
        cv2.polylines(ground, [px(points)], False, float(value),
                      thickness=max(1, round(width_m / GROUND_RES_M)), shift=4,
                      lineType=cv2.LINE_AA)

    stroke(path, 2 * (ROAD_HALF_WIDTH_M + SIDEWALK_M), 0.55)  # sidewalks (paving)
    stroke(path, 2 * ROAD_HALF_WIDTH_M, 0.22)  # asphalt
    asphalt = 0.8 + 0.4 * fractal_noise(rng, ground.shape, octaves=8)
    road_mask = np.abs(ground - 0.22) < 1e-3
    ground[road_mask] *= asphalt[road_mask]
    for side in (-1, 1):  # solid edge lines
        stroke(path + side * (ROAD_HALF_WIDTH_M - 0.3) * normals, 0.15, 0.85)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    dash = ((arc + dash_phase * 9.0) % 9.0) < 3.0  # dashed centre line: 3 m on, 6 m off
    for run in np.split(np.arange(len(path)), np.flatnonzero(np.diff(dash.astype(int))) + 1):
        if dash[run[0]] and len(run) > 1:
            stroke(path[run], 0.15, 0.9)
    paving = fractal_noise(rng, ground.shape, octaves=4)
    ground *= 0.85 + 0.3 * paving
    return ground.astype(np.float32), lo


def _facades(rng, path, normals):
    starts, ends, u0, heights, albedo = [], [], [], [], []
    for side in (-1, 1):
        line = path + side * FACADE_OFFSET_M * normals
        i, u = 0, 0.0
        while i < len(line) - 1:
            n_seg = int(rng.integers(12, 40))  # a building 12-40 m long
            height = float(rng.uniform(6.0, 25.0))
            shade = float(rng.uniform(0.35, 0.9))
            stop = min(i + n_seg, len(line) - 1)
            for j in range(i, stop):
                starts.append(line[j])
                ends.append(line[j + 1])
                u0.append(u)
                heights.append(height)
                albedo.append(shade)
                u += float(np.linalg.norm(line[j + 1] - line[j]))
            i = stop + int(rng.integers(0, 3))  # occasional gaps between buildings
    return Facades(np.array(starts), np.array(ends), np.array(u0), np.array(heights),
                   np.array(albedo))


def _facade_texture(rng, texel_m=0.1, width_m=64.0, height_m=32.0):
    """Plaster with rows of windows, mullions and grime, tiling along the street."""
    h, w = int(height_m / texel_m), int(width_m / texel_m)
    texture = 0.75 + 0.25 * fractal_noise(rng, (h, w), octaves=6)
    ys, xs = np.mgrid[0:h, 0:w] * texel_m
    window = ((xs % 3.0) > 0.8) & ((xs % 3.0) < 2.2) & ((ys % 3.2) > 0.9) & ((ys % 3.2) < 2.6)
    window &= ys > 1.0
    texture[window] = 0.15 + 0.25 * fractal_noise(rng, (h, w), octaves=3)[window]
    floor_lines = (ys % 3.2) < 0.12
    texture[floor_lines] *= 0.7
    return np.flipud(texture).astype(np.float32)  # row 0 = top of the texture


def _lights(path, normals, phase):
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    picks = np.searchsorted(arc, np.arange(phase * LIGHT_SPACING_M, arc[-1], LIGHT_SPACING_M))
    side = np.where(np.arange(len(picks)) % 2 == 0, 1.0, -1.0)[:, None]
    xy = path[picks] + side * (ROAD_HALF_WIDTH_M + 0.5) * normals[picks]
    return np.column_stack([xy, np.full(len(xy), LIGHT_HEIGHT_M)])


def build_world(motion, seed):
    """Build the street world around a CarMotion's path."""
    rng = np.random.default_rng(seed)
    # Where the dashes and lamp posts fall along the street is drawn per seed, from a stream of
    # its own (the rest of the world is as before). Fixed to the path, they put the same dash in
    # the same pixels at the start of every drive: at midnight the demo network then saw no
    # motion at every start and up to 0.66 m a frame at stops later in a drive.
    dash_phase, light_phase = np.random.default_rng([seed, 1]).uniform(0.0, 1.0, 2)
    path = _extend(_path_xy(motion))
    normals = _normals(path)
    ground, origin = _ground_map(rng, path, normals, dash_phase)
    return World(ground, origin, _facades(rng, path, normals), _facade_texture(rng), 0.1,
                 _lights(path, normals, light_phase))
