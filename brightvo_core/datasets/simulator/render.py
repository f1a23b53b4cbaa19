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

from brightvo_core.datasets.simulator.world import GROUND_RES_M
import cv2
import numpy as np

_AZIMUTH_BINS = 2048  # 0.04 deg per bin at KITTI's field of view: half a pixel
_FAR_M = 400.0
_LAMP_RANGE_M = 70.0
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
    """Renders mono8 frames of a World for one camera (intrinsics fixed)."""

    def __init__(self, world, intrinsics, lighting, seed=0):
        self.world = world
        self.lighting = lighting
        self.width, self.height = intrinsics.width, intrinsics.height
        self.rng = np.random.default_rng(seed)
        u, v = np.meshgrid(np.arange(self.width, dtype=np.float32) + 0.5,
                           np.arange(self.height, dtype=np.float32) + 0.5)
        # camera-frame rays (optical: z forward, x right, y down), unnormalised
        self._rays_cam = np.stack([(u - intrinsics.cx) / intrinsics.fx,
                                   (v - intrinsics.cy) / intrinsics.fy,
                                   np.ones_like(u)], axis=-1).reshape(-1, 3)
        self._K = intrinsics.K
        f = world.facades
        seg = f.end - f.start
        self._seg_len = np.linalg.norm(seg, axis=1)
        normal = np.stack([-seg[:, 1], seg[:, 0]], axis=1)
        normal /= np.maximum(self._seg_len[:, None], 1e-9)
        self._facade_sun = (0.55 + 0.45 * np.abs(normal @ _SUN_DIR[:2])).astype(np.float32)
        self._rain_layer = None

    def render(self, T_world_cam, T_world_body, speed_m_s):
        """One frame as uint8 (H, W)."""
        R, o = T_world_cam[:3, :3].astype(np.float32), T_world_cam[:3, 3].astype(np.float32)
        d = self._rays_cam @ R.T  # world ray directions, (N, 3), float32
        albedo, hit, kind, shade = self._cast(o, d)
        radiance = self._light(albedo, hit, kind, shade, d, o, T_world_body)
        image = radiance.reshape(self.height, self.width)
        image = self._lamp_glow(image, T_world_cam)
        if self.lighting.rain:
            image = self._rain(image)
        return self._sensor(image, speed_m_s)

    # --- geometry -------------------------------------------------------------------------
    def _cast(self, o, d):
        n = len(d)
        albedo = np.zeros(n, np.float32)
        kind = np.zeros(n, np.uint8)  # 0 sky, 1 ground, 2 facade
        t_hit = np.full(n, np.inf, np.float32)
        down = d[:, 2] < -1e-6
        t_ground = np.where(down, -o[2] / np.where(down, d[:, 2], -1.0), np.inf)
        t_ground = np.where(t_ground < _FAR_M, t_ground, np.inf).astype(np.float32)
        t_wall, u_wall, z_wall, index = self._facade_hits(o, d)
        wall = np.isfinite(t_wall) & (t_wall < t_ground)
        ground = np.isfinite(t_ground) & ~wall
        t_hit[ground], t_hit[wall] = t_ground[ground], t_wall[wall]
        kind[ground], kind[wall] = 1, 2
        hit = o + d * np.where(np.isfinite(t_hit), t_hit, 0.0)[:, None]
        albedo[ground] = self._lookup_ground(hit[ground, 0], hit[ground, 1])
        shade = np.ones(n, np.float32)
        if wall.any():
            f = self.world.facades
            albedo[wall] = self._lookup_facade(u_wall[wall], z_wall[wall]) * f.albedo[
                index[wall]]
            shade[wall] = self._facade_sun[index[wall]]
        sky = kind == 0
        elevation = d[sky, 2] / np.linalg.norm(d[sky], axis=1)
        albedo[sky] = 0.9 - 0.4 * np.clip(elevation, 0, 1)
        return albedo, hit, kind, shade

    def _facade_hits(self, o, d):
        """Nearest facade along each ray: (t, u along facade, height on it, segment index)."""
        n = len(d)
        azimuth = np.arctan2(d[:, 1], d[:, 0])
        lo, hi = float(azimuth.min()), float(azimuth.max())
        if hi - lo > np.pi:  # the field of view straddles +-pi: work in [0, 2 pi)
            azimuth = np.mod(azimuth, 2 * np.pi)
            lo, hi = float(azimuth.min()), float(azimuth.max())
        idx = self._visible_segments(o, lo, hi)
        if len(idx) == 0:
            return np.full(n, np.inf, np.float32), None, None, None
        s_bin, u_bin, height_bin, seg_bin = self._azimuth_table(o, lo, hi, idx)
        # per pixel: only look-ups in the azimuth table, then the ray's slope decides
        k = ((azimuth - lo) * ((_AZIMUTH_BINS - 1) / max(hi - lo, 1e-12)) + 0.5).astype(np.int32)
        np.clip(k, 0, _AZIMUTH_BINS - 1, out=k)
        t = s_bin[k] / np.maximum(np.hypot(d[:, 0], d[:, 1]), 1e-9)
        z = o[2] + t * d[:, 2]
        t[(z < 0) | (z > height_bin[k])] = np.inf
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
        return _remap_points(world.ground, col, row, cv2.BORDER_REFLECT)

    def _lookup_facade(self, u, z):
        texture, texel = self.world.facade_texture, self.world.facade_texel_m
        h, w = texture.shape
        col = np.mod(u / texel, w).astype(np.float32)
        row = (h - 1 - np.mod(z / texel, h)).astype(np.float32)
        return _remap_points(texture, col, row, cv2.BORDER_WRAP)

    # --- light ----------------------------------------------------------------------------
    def _light(self, albedo, hit, kind, shade, d, o, T_world_body):
        """
        Shade the hits: radiance = albedo x irradiance.

        Artificial light varies slowly across the image, so it is computed on every second
        pixel and interpolated; textures stay at full resolution.
        """
        L = self.lighting
        lit = kind > 0
        irradiance = np.where(kind == 0, L.sky, 0.15 * L.sky
                              + L.sun * np.where(kind == 1, 1.0, shade)).astype(np.float32)
        artificial = None
        if L.headlights > 0 or L.street_lights > 0:
            h, w = self.height, self.width
            coarse_hit = hit.reshape(h, w, 3)[::2, ::2].reshape(-1, 3)
            coarse_lit = lit.reshape(h, w)[::2, ::2].reshape(-1)
            light = np.zeros(len(coarse_hit), np.float32)
            if L.headlights > 0:
                light += L.headlights * self._headlights(coarse_hit, T_world_body)
            if L.street_lights > 0 and len(self.world.lights_xyz):
                light += L.street_lights * self._street_lights(coarse_hit, o)
            light *= coarse_lit
            artificial = cv2.resize(light.reshape((h + 1) // 2, (w + 1) // 2), (w, h),
                                    interpolation=cv2.INTER_LINEAR).reshape(-1)
            irradiance = irradiance + artificial * lit
        radiance = albedo * irradiance
        if L.wet:
            ground = kind == 1
            radiance[ground] *= 0.6  # wet asphalt is darker, and shiny:
            radiance += L.street_lights * self._glints(d, o, ground)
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

    def _glints(self, d, o, ground):
        """Wet road: each lamp's mirror image below the ground shows as a glint."""
        glint = np.zeros(len(d), np.float32)
        rays = d[ground]
        azimuth = np.arctan2(rays[:, 1], rays[:, 0])
        elevation = np.arctan2(rays[:, 2], np.hypot(rays[:, 0], rays[:, 1]))
        streaks = np.zeros(len(rays), np.float32)
        for lamp in self._near_lamps(o):
            mirror = np.array([lamp[0], lamp[1], -lamp[2]]) - o
            d_az = np.mod(azimuth - np.float32(np.arctan2(mirror[1], mirror[0])) + np.pi,
                          2 * np.pi) - np.pi
            near = np.abs(d_az) < 0.03  # the streak is narrow: only its pixels need the rest
            d_el = elevation[near] - np.float32(np.arctan2(mirror[2], np.hypot(*mirror[:2])))
            # rough water: narrow across, long along the line of sight (the familiar streak)
            streaks[near] += 2.0 * np.exp(-(d_az[near] / 0.006) ** 2 - (d_el / 0.06) ** 2)
        glint[ground] = streaks
        return glint

    def _lamp_glow(self, image, T_world_cam):
        """Draw the lamps themselves, with their halo, where the camera sees them."""
        strength = self.lighting.street_lights
        if strength <= 0:
            return image
        T_cam_world = np.linalg.inv(T_world_cam)
        points = (self.world.lights_xyz - 0) @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]
        glow = np.zeros_like(image)
        for x, y, z in points:
            if 1.0 < z < 150.0:
                u, v, _ = self._K @ [x / z, y / z, 1.0]
                if -20 <= u < self.width + 20 and -20 <= v < self.height + 20:
                    radius = max(1, int(200.0 / z))
                    cv2.circle(glow, (int(u), int(v)), radius, 20.0 * strength, -1,
                               cv2.LINE_AA)
        return image + cv2.GaussianBlur(glow, (0, 0), 3.0)

    def _rain(self, image):
        if self._rain_layer is None or self.rng.random() < 0.5:
            layer = np.zeros_like(image)
            for _ in range(400):
                x, y = self.rng.integers(0, self.width), self.rng.integers(0, self.height)
                length = int(self.rng.integers(8, 25))
                cv2.line(layer, (int(x), int(y)), (int(x + length * 0.25), int(y + length)),
                         0.08, 1, cv2.LINE_AA)
            self._rain_layer = cv2.GaussianBlur(layer, (0, 0), 0.8)
        haze = 0.02 + 0.9 * image
        return haze + self._rain_layer

    # --- sensor ---------------------------------------------------------------------------
    def _sensor(self, image, speed_m_s):
        L = self.lighting
        signal = image * L.exposure * 200.0  # linear counts before gamma
        blur = L.blur_m * speed_m_s
        if blur > 0.02:  # forward motion: a zoom blur, blending slightly rescaled copies
            signal = _zoom_blur(signal, scale=min(0.04, blur / 10.0))
        noise = self.rng.standard_normal(signal.shape, dtype=np.float32)
        noisy = signal + noise * np.sqrt(L.read_noise ** 2
                                         + L.shot_noise * np.maximum(signal, 0.0))
        # gamma through a 1/16-count table: the same 8-bit result as the power law, cheaper
        index = np.clip(noisy * _GAMMA_STEPS, 0, len(_GAMMA_TABLE) - 1).astype(np.int32)
        return _GAMMA_TABLE[index]


def _remap_points(texture, col, row, border):
    """Bilinear texture lookups at N points (OpenCV maps must be under 32767 wide)."""
    n = len(col)
    if n == 0:
        return np.zeros(0, np.float32)
    width = 4096
    pad = (-n) % width
    maps = [np.pad(m, (0, pad)).reshape(-1, width) for m in (col, row)]
    return cv2.remap(texture, maps[0], maps[1], cv2.INTER_LINEAR,
                     borderMode=border).reshape(-1)[:n]


def _zoom_blur(image, scale, steps=3):
    h, w = image.shape
    total = image.copy()
    for i in range(1, steps):
        s = 1.0 + scale * i / (steps - 1)
        M = np.array([[s, 0, (1 - s) * w / 2], [0, s, (1 - s) * h / 2]], np.float32)
        total += cv2.warpAffine(image, M, (w, h), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_REPLICATE)
    return total / steps
