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
Per-pixel ray casting of the street world, lighting by condition, and a camera sensor model.

Every pixel's ray is cast against the ground plane and, through a table over the ray's
azimuth, against the facades (in a 2.5-D world a ray's horizontal direction decides which wall
it can hit; its slope decides whether it hits below the roof line). Light: sun and sky by day;
headlight cones, street lights and their wet-road reflections at night. The sensor adds
exposure, shot and read noise, motion blur, gamma and 8-bit quantisation.
"""

from dataclasses import dataclass

from brightvo_core.datasets.simulator.lens import Lens
from brightvo_core.datasets.simulator.world import GROUND_RES_M
import cv2
import numpy as np

# where a pixel's ray is cast, from its corner: pixel (c, r) looks through (c + 0.5, r + 0.5)
# of the camera matrix, where OpenCV (and so the tracker) puts pixel c's centre at c
PIXEL_CENTRE = 0.5
_AZIMUTH_BINS = 2048  # 0.04 deg per bin at KITTI's field of view: half a pixel
_FAR_M = 400.0
_LAMP_RANGE_M = 70.0
_LIGHT_STEP = 4  # artificial light: one sample per 4 x 4 pixels
_GAMMA_STEPS = 16
_GAMMA_TABLE = np.clip(255.0 * np.power(np.arange(256 * _GAMMA_STEPS) / (255.0 * _GAMMA_STEPS),
                                        1 / 2.2) + 0.5, 0, 255).astype(np.uint8)


@dataclass(frozen=True)
class Lighting:
    """One lighting condition (all radiances relative to a sunlit grey wall = 1)."""

    name: str
    sun: float
    sky: float
    exposure: float
    street_lights: float
    headlights: float
    read_noise: float  # in 8-bit counts at the sensor output, before gamma
    shot_noise: float  # variance per unit of signal (counts)
    blur_m: float  # motion blur: metres travelled during the exposure, per m/s of speed
    wet: bool = False
    rain: bool = False


CONDITIONS = {
    'day': Lighting('day', sun=1.0, sky=1.0, exposure=1.0, street_lights=0.0, headlights=0.0,
                    read_noise=0.8, shot_noise=0.02, blur_m=0.002),
    'dusk': Lighting('dusk', sun=0.12, sky=0.15, exposure=0.6, street_lights=0.4,
                     headlights=0.4, read_noise=1.0, shot_noise=0.05, blur_m=0.008),
    'night': Lighting('night', sun=0.0, sky=0.01, exposure=0.25, street_lights=1.0,
                      headlights=0.8, read_noise=0.8, shot_noise=0.1, blur_m=0.02),
    'midnight': Lighting('midnight', sun=0.0, sky=0.002, exposure=0.25, street_lights=0.0,
                         headlights=0.6, read_noise=1.0, shot_noise=0.15, blur_m=0.025),
    'rain': Lighting('rain', sun=0.04, sky=0.05, exposure=0.35, street_lights=0.8,
                     headlights=0.7, read_noise=0.8, shot_noise=0.08, blur_m=0.015, wet=True,
                     rain=True),
}
_SUN_DIR = np.array([0.4, 0.3, 0.87]) / np.linalg.norm([0.4, 0.3, 0.87])


class Renderer:
    """
    Renders mono8 frames of a World for one camera (intrinsics fixed).

    ``render`` keeps no state between calls (its noise comes from the seed and the frame's
    ``noise_key``), so frames render in any order, on several threads, with the same result.
    """

    def __init__(self, world, intrinsics, lighting, seed=0):
        self.world = world
        self.lighting = lighting
        # a distorting lens: the scene is cast as a wider pinhole image, then warped
        self.lens = Lens(intrinsics) if intrinsics.distorted else None
        intrinsics = self.lens.canvas if self.lens else intrinsics
        self.width, self.height = intrinsics.width, intrinsics.height
        self.seed = seed
        # camera rays (optical: z forward, x right, y down; z = 1) are separable: x depends on
        # the column only, y on the row only, so a world ray is a sum of a row and a column
        # term (``_world_rays``), and |ray| does not change with the camera's rotation
        self._ray_x = ((np.arange(self.width) + PIXEL_CENTRE - intrinsics.cx)
                       / intrinsics.fx).astype(np.float32)
        self._ray_y = ((np.arange(self.height) + PIXEL_CENTRE - intrinsics.cy)
                       / intrinsics.fy).astype(np.float32)
        self._ray_norm2 = self._ray_y[:, None] ** 2 + self._ray_x[None, :] ** 2 + 1.0
        self._ray_norm = np.sqrt(self._ray_norm2)
        self._K = intrinsics.K
        f = world.facades
        seg = f.end - f.start
        self._seg_len = np.linalg.norm(seg, axis=1)
        normal = np.stack([-seg[:, 1], seg[:, 0]], axis=1)
        normal /= np.maximum(self._seg_len[:, None], 1e-9)
        self._facade_sun = (0.55 + 0.45 * np.abs(normal @ _SUN_DIR[:2])).astype(np.float32)

    def render(self, T_world_cam, T_world_body, speed_m_s, noise_key=()):
        """
        One frame as uint8 (H, W).

        ``noise_key`` (non-negative ints, e.g. frame index and camera) picks the frame's sensor
        noise and rain: the same key and seed give the same image.
        """
        return self.render_with_depth(T_world_cam, T_world_body, speed_m_s, noise_key)[0]

    def render_with_depth(self, T_world_cam, T_world_body, speed_m_s, noise_key=()):
        """
        Return ``render``'s frame and its true depth (H, W) float32 in m, 0 where sky.

        Depth is the camera z of each pixel's hit: the rays are cast with z = 1, so the ray
        parameter is the depth. None through a distorting lens (it is cast on the wider canvas).
        """
        rng = np.random.default_rng([self.seed, *noise_key])
        R, o = T_world_cam[:3, :3].astype(np.float32), T_world_cam[:3, 3].astype(np.float32)
        d = self._world_rays(R)
        albedo, t_hit, kind, shade = self._cast(o, d)
        T_cam_world = np.linalg.inv(T_world_cam)
        image = self._light(albedo, t_hit, kind, shade, d, o, R, T_world_body, T_cam_world)
        image = self._lamp_glow(image, T_cam_world)
        if self.lighting.rain:
            image = self._rain(image, rng)
        if self.lens:
            image = self.lens.warp(image)
        return self._sensor(image, speed_m_s, rng), None if self.lens else t_hit

    def _world_rays(self, R, rows=slice(None), cols=slice(None)):
        """World directions of the pixels' rays (unnormalised) as three (h, w) arrays."""
        x, y = self._ray_x[cols], self._ray_y[rows]
        return tuple((R[i, 0] * x)[None, :] + (R[i, 1] * y + R[i, 2])[:, None] for i in range(3))

    # --- geometry -------------------------------------------------------------------------
    def _cast(self, o, d):
        """
        Return per pixel: albedo, ray parameter t of the hit, kind and sun shading.

        Kind is 0 for sky (t = 0), 1 for ground, 2 for a facade; the shading is the facade's
        orientation to the sun (1 elsewhere).
        """
        dx, dy, dz = d
        down = dz < -1e-6
        t_ground = np.where(down, -o[2] / np.where(down, dz, -1.0), np.inf)
        t_ground = np.where(t_ground < _FAR_M, t_ground, np.inf).astype(np.float32)
        facade = self._facade_hits(o, d)
        t_wall = facade[0] if facade is not None else np.full_like(t_ground, np.inf)
        wall = t_wall < t_ground
        ground = np.isfinite(t_ground) & ~wall
        kind = np.where(wall, np.uint8(2), ground.astype(np.uint8))
        t_hit = np.where(wall, t_wall, np.where(ground, t_ground, 0.0)).astype(np.float32)
        # textures are looked up for every pixel (a whole-image remap costs less than
        # gathering the pixels of each kind first) and the kind picks one
        road = self._lookup_ground(o[0] + dx * t_hit, o[1] + dy * t_hit)
        sky = 0.9 - 0.4 * np.clip(dz / self._ray_norm, 0.0, 1.0)
        albedo = np.where(ground, road, sky)
        shade = np.ones_like(t_hit)
        if facade is not None:
            _, u, z, segment = facade
            texture = self._lookup_facade(np.where(wall, u, 0.0), np.where(wall, z, 0.0))
            albedo = np.where(wall, texture * self.world.facades.albedo[segment], albedo)
            shade = np.where(wall, self._facade_sun[segment], shade)
        return albedo.astype(np.float32), t_hit, kind, shade.astype(np.float32)

    def _facade_hits(self, o, d):
        """Nearest facade along each ray: (t, u along facade, height on it, segment index)."""
        dx, dy, dz = d
        azimuth = np.arctan2(dy, dx)
        lo, hi = float(azimuth.min()), float(azimuth.max())
        if hi - lo > np.pi:  # the field of view straddles +-pi: work in [0, 2 pi)
            azimuth = np.mod(azimuth, 2 * np.pi)
            lo, hi = float(azimuth.min()), float(azimuth.max())
        idx = self._visible_segments(o, lo, hi)
        if len(idx) == 0:
            return None
        s_bin, u_bin, height_bin, seg_bin = self._azimuth_table(o, lo, hi, idx)
        # per pixel: only look-ups in the azimuth table, then the ray's slope decides
        k = ((azimuth - lo) * ((_AZIMUTH_BINS - 1) / max(hi - lo, 1e-12)) + 0.5).astype(np.int32)
        np.clip(k, 0, _AZIMUTH_BINS - 1, out=k)
        horizontal = np.sqrt(np.maximum(self._ray_norm2 - dz * dz, 1e-18))
        t = s_bin[k] / horizontal
        z = o[2] + t * dz
        t = np.where((z < 0) | (z > height_bin[k]), np.inf, t)
        return t, u_bin[k], z, seg_bin[k]

    def _azimuth_table(self, o, lo, hi, idx):
        """
        Cast one ray per azimuth bin against the visible facades, in 2-D.

        Returns per bin: the horizontal distance to the nearest facade, the texture
        coordinate along it, its building height and its segment index.
        """
        f = self.world.facades
        bins = np.linspace(lo, hi, _AZIMUTH_BINS, dtype=np.float32)
        ray = np.stack([np.cos(bins), np.sin(bins)], axis=1)  # (B, 2)
        a = (f.start[idx] - o[:2]).astype(np.float32)  # (S, 2)
        e = (f.end[idx] - f.start[idx]).astype(np.float32)
        # solve s * ray = a + w * e for s (distance along the ray) and w in [0, 1]
        denom = ray[:, None, 0] * e[None, :, 1] - ray[:, None, 1] * e[None, :, 0]
        denom[np.abs(denom) < 1e-9] = np.inf
        s = (a[None, :, 0] * e[None, :, 1] - a[None, :, 1] * e[None, :, 0]) / denom
        w = (a[None, :, 0] * ray[:, None, 1] - a[None, :, 1] * ray[:, None, 0]) / denom
        s[(s <= 0.1) | (w < 0) | (w > 1)] = np.inf
        best = np.argmin(s, axis=1)
        rows = np.arange(len(bins))
        seg = idx[best]
        u = (f.u0_m[seg] + w[rows, best] * self._seg_len[seg]).astype(np.float32)
        return s[rows, best], u, f.height_m[seg].astype(np.float32), seg

    def _visible_segments(self, o, lo, hi):
        """Facade segments near enough whose azimuth span meets the field of view."""
        f = self.world.facades
        a, b = f.start - o[:2], f.end - o[:2]
        near = np.minimum(np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)) < _FAR_M / 2
        centre, half = (lo + hi) / 2, (hi - lo) / 2

        def offset(p):  # azimuth relative to the view centre, in (-pi, pi]
            return np.angle(np.exp(1j * (np.arctan2(p[:, 1], p[:, 0]) - centre)))

        oa, ob = offset(a), offset(b)
        inside = (np.abs(oa) <= half) | (np.abs(ob) <= half)
        straddles = (np.sign(oa) != np.sign(ob)) & (np.abs(oa - ob) < np.pi)  # spans the view
        return np.flatnonzero(near & (inside | straddles))

    def _lookup_ground(self, x, y):
        world = self.world
        col = ((x - world.ground_origin_xy[0]) / GROUND_RES_M).astype(np.float32)
        row = ((y - world.ground_origin_xy[1]) / GROUND_RES_M).astype(np.float32)
        return cv2.remap(world.ground, col, row, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)

    def _lookup_facade(self, u, z):
        texture, texel = self.world.facade_texture, self.world.facade_texel_m
        h, w = texture.shape
        # wrapped into the texture here (remap's fixed-point maps overflow far out), by floor:
        # np.mod costs 5x more
        col, row = (u * (1.0 / texel)).astype(np.float32), (z * (1.0 / texel)).astype(np.float32)
        col -= w * np.floor(col * (1.0 / w))
        row = (h - 1) - (row - h * np.floor(row * (1.0 / h)))
        return cv2.remap(texture, col, row, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)

    # --- light ----------------------------------------------------------------------------
    def _light(self, albedo, t_hit, kind, shade, d, o, R, T_world_body, T_cam_world):
        """
        Shade the hits: radiance = albedo x irradiance.

        Artificial light varies slowly across the image, so it is computed on every
        ``_LIGHT_STEP``-th pixel of every ``_LIGHT_STEP``-th row and interpolated; textures stay
        at full resolution.
        """
        L = self.lighting
        lit = kind > 0
        irradiance = np.where(lit, 0.15 * L.sky + L.sun * shade, L.sky).astype(np.float32)
        if L.headlights > 0 or L.street_lights > 0:
            grid = slice(_LIGHT_STEP // 2, None, _LIGHT_STEP)
            t = t_hit[grid, grid]
            points = np.stack([o[i] + ray * t for i, ray in enumerate(
                self._world_rays(R, grid, grid))], axis=-1).reshape(-1, 3)
            light = np.zeros(len(points), np.float32)
            if L.headlights > 0:
                light += L.headlights * self._headlights(points, T_world_body)
            if L.street_lights > 0 and len(self.world.lights_xyz):
                light += L.street_lights * self._street_lights(points, o)
            light = light.reshape(t.shape) * lit[grid, grid]
            artificial = cv2.resize(light, (self.width, self.height),
                                    interpolation=cv2.INTER_LINEAR)
            irradiance += artificial * lit
        radiance = albedo * irradiance
        if L.wet:  # wet asphalt is darker, and shiny
            ground = kind == 1
            radiance *= np.where(ground, np.float32(0.6), np.float32(1.0))
            radiance += L.street_lights * self._glints(d, o, ground, T_cam_world)
        return radiance

    def _headlights(self, points, T_world_body):
        """Two forward cones with a sharp cut-off and inverse-square falloff."""
        R, t = T_world_body[:3, :3], T_world_body[:3, 3]
        local = (points - t) @ R  # body frame: x forward, y left, z up
        total = np.zeros(len(points), np.float32)
        for y in (-0.7, 0.7):
            rel = local - [2.0, y, 0.6]
            dist = np.linalg.norm(rel, axis=1) + 1e-3
            cos_angle = rel[:, 0] / dist
            vertical = -rel[:, 2] / dist  # dipped beam: aimed slightly down
            cone = np.exp(-((1 - cos_angle) / 0.02)) * (vertical > -0.02)
            total += (cone * 60.0 / (dist ** 2 + 4.0)).astype(np.float32)
        return total

    def _near_lamps(self, o):
        lights = self.world.lights_xyz
        return lights[np.linalg.norm(lights[:, :2] - o[:2], axis=1) < _LAMP_RANGE_M]

    def _street_lights(self, points, o):
        """Irradiance from the street lamps near the camera (inverse square)."""
        street = np.zeros(len(points), np.float32)
        for lamp in self._near_lamps(o).astype(np.float32):
            rel = points - lamp
            street += 40.0 / (np.einsum('ij,ij->i', rel, rel) + 1.0)
        return street

    def _glints(self, d, o, ground, T_cam_world):
        """
        Wet road: each lamp's mirror image below the ground shows as a glint.

        A streak is narrow in azimuth, so each is evaluated only in the image box around the
        mirror image's projection that can hold it.
        """
        glint = np.zeros(ground.shape, np.float32)
        K = self._K
        for lamp in self._near_lamps(o):
            mirror = np.array([lamp[0], lamp[1], -lamp[2]])
            x, y, z = T_cam_world[:3, :3] @ mirror + T_cam_world[:3, 3]
            if z < 0.5:  # behind the camera: its streak is out of view
                continue
            box = self._glint_box(K[0, 0] * x / z + K[0, 2], K[1, 1] * y / z + K[1, 2])
            if box is None:
                continue
            bx, by, bz = (ray[box] for ray in d)
            rel = (mirror - o).astype(np.float32)
            d_az = np.mod(np.arctan2(by, bx) - np.arctan2(rel[1], rel[0]) + np.pi,
                          2 * np.pi) - np.pi
            d_el = (np.arctan2(bz, np.hypot(bx, by))
                    - np.arctan2(rel[2], np.hypot(rel[0], rel[1])))
            # rough water: narrow across, long along the line of sight (the familiar streak)
            streak = 2.0 * np.exp(-(d_az / 0.006) ** 2 - (d_el / 0.06) ** 2)
            glint[box] += np.where(ground[box] & (np.abs(d_az) < 0.03), streak, 0.0)
        return glint

    def _glint_box(self, u, v):
        """Pixel box holding a streak centred on (u, v): +-0.03 rad across, +-0.2 rad along."""
        fx, fy, cx = self._K[0, 0], self._K[1, 1], self._K[0, 2]
        # off-axis, an angle spans more pixels (1 / cos^2 of the pixel's angle)
        half_w = 0.03 * fx * 1.2 * (1.0 + ((u - cx) / fx) ** 2) + 3
        half_h = 0.2 * fy * 1.4 + 3
        c0, c1 = max(0, int(u - half_w)), min(self.width, int(u + half_w) + 1)
        r0, r1 = max(0, int(v - half_h)), min(self.height, int(v + half_h) + 1)
        if c0 >= c1 or r0 >= r1:
            return None
        return slice(r0, r1), slice(c0, c1)

    def _lamp_glow(self, image, T_cam_world):
        """Draw the lamps themselves, with their halo, where the camera sees them."""
        strength = self.lighting.street_lights
        if strength <= 0:
            return image
        points = self.world.lights_xyz @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]
        glow = np.zeros_like(image)
        for x, y, z in points:
            if 1.0 < z < 150.0:
                u, v, _ = self._K @ [x / z, y / z, 1.0]
                if -20 <= u < self.width + 20 and -20 <= v < self.height + 20:
                    radius = max(1, int(200.0 / z))
                    cv2.circle(glow, (int(u), int(v)), radius, 20.0 * strength, -1,
                               cv2.LINE_AA)
        return image + cv2.GaussianBlur(glow, (0, 0), 3.0)

    def _rain(self, image, rng):
        layer = np.zeros_like(image)
        for _ in range(400):
            x, y = rng.integers(0, self.width), rng.integers(0, self.height)
            length = int(rng.integers(8, 25))
            cv2.line(layer, (int(x), int(y)), (int(x + length * 0.25), int(y + length)),
                     0.08, 1, cv2.LINE_AA)
        haze = 0.02 + 0.9 * image
        return haze + cv2.GaussianBlur(layer, (0, 0), 0.8)

    # --- sensor ---------------------------------------------------------------------------
    def _sensor(self, image, speed_m_s, rng):
        L = self.lighting
        signal = image * L.exposure * 200.0  # linear counts before gamma
        blur = L.blur_m * speed_m_s
        if blur > 0.02:  # forward motion: a zoom blur, blending slightly rescaled copies
            signal = _zoom_blur(signal, scale=min(0.04, blur / 10.0))
        noise = rng.standard_normal(signal.shape, dtype=np.float32)
        noisy = signal + noise * np.sqrt(L.read_noise ** 2
                                         + L.shot_noise * np.maximum(signal, 0.0))
        # gamma through a 1/16-count table: the same 8-bit result as the power law, cheaper
        index = np.clip(noisy * _GAMMA_STEPS, 0, len(_GAMMA_TABLE) - 1).astype(np.int32)
        return _GAMMA_TABLE[index]


def _zoom_blur(image, scale, steps=3):
    h, w = image.shape
    total = image.copy()
    for i in range(1, steps):
        s = 1.0 + scale * i / (steps - 1)
        M = np.array([[s, 0, (1 - s) * w / 2], [0, s, (1 - s) * h / 2]], np.float32)
        total += cv2.warpAffine(image, M, (w, h), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_REPLICATE)
    return total / steps
