"""Fast vectorised renderer of the forward camera (grayscale, default 320x240).

How it works (all numpy, no per-pixel Python):

* Per camera, once: the viewing direction of every image column (pinhole,
  focal length from the horizontal field of view), the elevation slope of every
  row, and for every row the horizontal distance at which its ray meets the
  floor (rows below the horizon) or the ceiling (rows above).
* Per world, once: a texture *atlas* holding every wall piece side by side
  (``_RES_WALL`` texels per metre along the wall and up), with doors and bright
  distractors painted in, and two plane maps over the floor plan (``_RES_PLANE``
  texels per metre): the floor and the ceiling with its lights.
* Per frame: one 2-D ray cast per column against all wall pieces (a
  columns x walls array) gives the wall hit distance and the position along the
  wall; each pixel is a wall pixel when the height at which its ray meets that
  wall lies between floor and ceiling, otherwise it shows the plane its row
  looks at. Two gathers (atlas and plane maps), one select, an optional glare
  (bloom) around saturated lights, exposure, sensor noise from a pre-drawn bank,
  clip to uint8.

Grey levels: surfaces carry an albedo (0-255 at exposure 1); lights carry a
brightness that may exceed 255 so that they saturate and bloom, as fluorescent
tubes do on a real camera. The image coordinate of the optical axis is the
image centre (shifted up/down by the tilt, see :class:`~.world.CameraSpec`).
"""

from __future__ import annotations

import math
import time

import cv2
import numpy as np

from .camera import CameraSpec, FisheyeLens, Sensor, glare, grey_to_linear, pitch_up
from .lighting import Illumination
from .world import Surface, World, feature_line

_RES_WALL = 40.0  # wall texels per metre (2.5 cm)
_RES_PLANE = 25.0  # floor/ceiling texels per metre (4 cm)


def _smooth_noise(rng: np.random.Generator, shape: tuple[int, int], cell: int) -> np.ndarray:
    """Zero-mean, unit-peak smooth noise of ``shape`` with blobs ~``cell`` texels."""
    h, w = shape
    coarse = rng.uniform(-1.0, 1.0, (max(2, h // cell + 2), max(2, w // cell + 2)))
    return cv2.resize(coarse.astype(np.float32), (w, h), interpolation=cv2.INTER_CUBIC)


def _wall_texture(surface: Surface, length_m: float, height_m: float,
                  rng: np.random.Generator, u_offset_m: float = 0.0) -> np.ndarray:
    """Texture of one wall piece, rows = height (row 0 at the floor), grey levels."""
    w = int(math.ceil(length_m * _RES_WALL)) + 2
    h = int(math.ceil(height_m * _RES_WALL)) + 2
    a = surface.effective_albedo
    tex = np.full((h, w), a, dtype=np.float32)
    if surface.style != "textured":
        return tex
    c = surface.contrast
    tex += 0.30 * c * _smooth_noise(rng, (h, w), 24)  # blotches ~0.6 m
    tex += 0.10 * c * rng.uniform(-1.0, 1.0, (h, w)).astype(np.float32)  # grain
    # vertical panel seams every 1.2 m (in world units along the wall)
    u = (np.arange(w) / _RES_WALL + u_offset_m) % 1.2
    tex[:, u < 0.03] -= 0.5 * c
    # a horizontal rail at 0.9 m and a dark skirting board below 0.12 m
    z = np.arange(h) / _RES_WALL
    tex[(z > 0.88) & (z < 0.94), :] += 0.4 * c
    tex[z < 0.12, :] = 0.45 * a
    return tex


def _paint_feature(tex: np.ndarray, u0: int, u1: int, z0: int, z1: int, kind: str,
                   wall_albedo: float, contrast: float, brightness: float) -> None:
    """Paint a door or a distractor into texture columns [u0, u1), rows [z0, z1)."""
    if u1 <= u0 or z1 <= z0:
        return
    block = tex[z0:z1, u0:u1]
    hh, ww = block.shape
    if kind == "door":
        body = max(5.0, wall_albedo + contrast)
        block[:] = body
        f = max(1, int(0.05 * _RES_WALL))  # 5 cm frame, darker or lighter than the body
        frame = max(5.0, wall_albedo + 0.5 * contrast - 20.0)
        block[:, :f] = frame
        block[:, -f:] = frame
        block[-f:, :] = frame
        # a handle at 1.0 m
        hz = int(1.0 * _RES_WALL) - z0
        if 0 <= hz < hh - 2 and ww > 8:
            block[hz:hz + 2, ww - 6:ww - 3] = 200.0
    elif kind == "lit-box":
        # a vending machine: a saturated front panel with a darker frame and slot
        block[:] = brightness
        f = max(1, int(0.06 * _RES_WALL))
        block[:, :f] = 60.0
        block[:, -f:] = 60.0
        block[:f, :] = 60.0
        block[: max(1, hh // 5), :] = 70.0  # the dispenser bay at the bottom
    elif kind == "glass":
        # a glass door: dark transparent panel mirroring the ceiling lights as
        # bright horizontal streaks in its upper half, with a metal frame
        block[:] = 45.0
        for frac in (0.62, 0.74, 0.84, 0.92):
            r = int(frac * hh)
            block[r:r + max(1, hh // 30), int(0.15 * ww):int(0.85 * ww)] = brightness
        f = max(1, int(0.04 * _RES_WALL))
        block[:, :f] = 170.0
        block[:, -f:] = 170.0
        block[-f:, :] = 170.0
    else:  # poster: a framed picture (dark frame, white mat, smooth blotchy picture)
        rng = np.random.default_rng([u0, z0, 0x9057])
        block[:] = 40.0
        f = max(1, int(0.03 * _RES_WALL))
        block[f:hh - f, f:ww - f] = 235.0
        m = f + max(1, int(0.04 * _RES_WALL))
        if hh - 2 * m > 2 and ww - 2 * m > 2:
            pic = 130.0 + 70.0 * _smooth_noise(rng, (hh - 2 * m, ww - 2 * m), 8)
            pic += 25.0 * _smooth_noise(rng, (hh - 2 * m, ww - 2 * m), 3)
            block[m:hh - m, m:ww - m] = pic


def _plane_base(world: World, rng: np.random.Generator) -> tuple[np.ndarray, float, float]:
    """Floor and ceiling textures (no lights) over the world bounds, (2, H, W) float32,
    ``_RES_PLANE`` texels per metre, and the world (x, y) of texel (0, 0)'s corner."""
    x0, x1, y0, y1 = world.bounds(margin=1.0)
    w = int(math.ceil((x1 - x0) * _RES_PLANE)) + 1
    h = int(math.ceil((y1 - y0) * _RES_PLANE)) + 1
    xs = x0 + (np.arange(w) + 0.5) / _RES_PLANE
    ys = y0 + (np.arange(h) + 0.5) / _RES_PLANE
    maps = np.empty((2, h, w), dtype=np.float32)
    # floor: 0.5 m tiles with per-tile shade and dark grout
    fl = world.floor_surface
    maps[0] = fl.effective_albedo
    if fl.style == "textured":
        ti = np.floor(xs / 0.5).astype(np.int64)
        tj = np.floor(ys / 0.5).astype(np.int64)
        shade_tab = rng.uniform(-0.5, 0.5, (64, 64)).astype(np.float32) * fl.contrast
        maps[0] += shade_tab[tj[:, None] % 64, ti[None, :] % 64]
        maps[0] += 0.15 * fl.contrast * _smooth_noise(rng, (h, w), 10)
        grout_x = (xs % 0.5) < 0.03
        grout_y = (ys % 0.5) < 0.03
        maps[0][:, grout_x] -= 0.6 * fl.contrast
        maps[0][grout_y, :] -= 0.6 * fl.contrast
    # ceiling: 0.6 m acoustic tiles with a light grid
    ce = world.ceiling_surface
    maps[1] = ce.effective_albedo
    if ce.style == "textured":
        maps[1] += 0.2 * ce.contrast * _smooth_noise(rng, (h, w), 15)
        maps[1][:, (xs % 0.6) < 0.03] -= 0.5 * ce.contrast
        maps[1][(ys % 0.6) < 0.03, :] -= 0.5 * ce.contrast
    return maps, x0, y0


def _paint_lights(ceiling: np.ndarray, world: World, x0: float, y0: float, res: float,
                  lit: float = 1.0) -> None:
    """Paint every ceiling light into the ceiling map (``res`` texels per metre).

    ``panel``: a uniform rectangle. ``recessed``: the rectangle with a 3 x 3 grid
    of louvre bars at half brightness and a 2 cm frame at 0.8 of the ceiling.
    ``round`` lights: a disc of diameter ``size_x`` with a 2 cm trim ring.
    A light that is off is a dark fixture (0.6 of the ceiling albedo). ``lit``
    scales the fixtures' non-emitting parts (the ceiling's illumination factor).
    """
    albedo = world.ceiling_surface.effective_albedo * lit
    for li in world.lights:
        cx = int(round((li.x - x0) * res))
        cy = int(round((li.y - y0) * res))
        hx = max(1, int(round(0.5 * li.size_x * res)))
        hy = max(1, int(round(0.5 * li.size_y * res)))
        level = li.brightness if li.on else 0.6 * albedo
        if li.shape == "rect" and li.kind == "panel":
            ys_, xs_ = slice(max(0, cy - hy), cy + hy), slice(max(0, cx - hx), cx + hx)
            ceiling[ys_, xs_] = level
            continue
        trim = max(1, int(round(0.02 * res)))
        ya, yb, xa, xb = max(0, cy - hy - trim), cy + hy + trim, max(0, cx - hx - trim), cx + hx + trim
        block = ceiling[ya:yb, xa:xb]
        yy = (np.arange(ya, ya + block.shape[0]) + 0.5 - cy)[:, None]
        xx = (np.arange(xa, xa + block.shape[1]) + 0.5 - cx)[None, :]
        if li.shape == "round":
            r2 = (xx * xx + yy * yy) / (hx * hx)
            block[r2 <= ((hx + trim) / hx) ** 2] = 0.8 * albedo
            block[r2 <= 1.0] = level
            continue
        inner = (np.abs(xx) < hx) & (np.abs(yy) < hy)
        frame = ~inner
        block[frame] = 0.8 * albedo
        block[inner] = level
        if li.on:  # a louvre grid: two bars each way at a third and two thirds
            bar = max(1, int(round(0.015 * res)))
            for f in (-1.0 / 6.0, 1.0 / 6.0):
                block[(np.abs(xx - f * 2 * hx) < bar) & inner] = 0.5 * level
                block[(np.abs(yy - f * 2 * hy) < bar) & inner] = 0.5 * level


def _plane_maps(world: World, rng: np.random.Generator, upsample: int = 1,
                illum: Illumination | None = None, d_ref: float = 0.0
                ) -> tuple[np.ndarray, float, float, float]:
    """Floor and ceiling radiance maps, (2, H, W) float32 grey levels, with the lights;
    ``upsample`` times the base resolution (the lights are painted at the finer one).
    With ``illum`` the floor is lit by the fixtures (irradiance ``d_ref`` shows the
    albedo) and the ceiling gets the ambient light only.
    Returns the maps, the world (x, y) of the maps' corner and texels per metre."""
    maps, x0, y0 = _plane_base(world, rng)
    if illum is not None:
        h, w = maps.shape[1:]
        xs = x0 + (np.arange(w) + 0.5) / _RES_PLANE
        ys = y0 + (np.arange(h) + 0.5) / _RES_PLANE
        maps[0] *= illum.factor(illum.floor(xs, ys), d_ref)
        maps[1] *= np.float32(illum.ambient)
    if upsample > 1:
        maps = np.ascontiguousarray(maps.repeat(upsample, axis=1).repeat(upsample, axis=2))
    res = _RES_PLANE * upsample
    _paint_lights(maps[1], world, x0, y0, res, 1.0 if illum is None else illum.ambient)
    np.maximum(maps, 0.0, out=maps)
    return maps, x0, y0, res


class Renderer:
    """Renders the camera view of a :class:`World` at a pose.

    ``render(x, y, theta, v, omega)`` takes the camera position in metres,
    heading in radians (REP 103) and, for the motion blur of the physical
    cameras, the forward speed (m/s) and yaw rate (rad/s) during the exposure;
    it returns an ``(height, width)`` uint8 image. ``camera`` is a
    :class:`CameraSpec`, a profile name (the world's own ``[camera]`` keys
    still apply) or ``None`` (the world's camera). Sensor noise is drawn from
    ``seed``; textures are fixed by ``world.texture_seed`` so every run of a
    world sees the same building, and a physical camera's fixed pattern by its
    ``sensor_seed``.
    """

    def __init__(self, world: World, camera: CameraSpec | str | None = None, seed: int = 0,
                 noise_bank: int = 8) -> None:
        self.world = world
        if camera is None:
            cam = world.camera
        elif isinstance(camera, str):
            cam = world.with_camera(camera).camera
        else:
            cam = camera
        self.camera = cam
        tex_rng = np.random.default_rng(world.texture_seed)
        self._rng = np.random.default_rng(seed)
        if cam.lens == "fisheye":
            self._setup_fisheye(cam)
        else:
            self._setup_pinhole(cam)
        h_cam, h_ceil = cam.height_m, world.ceiling_m
        row_slope = self._row_slope64
        with np.errstate(divide="ignore"):
            plane_s = np.where(row_slope > 0, (h_ceil - h_cam) / row_slope, h_cam / -row_slope)
        plane_s[~np.isfinite(plane_s)] = 1e6
        self._plane_s = plane_s.astype(np.float32)[:, None]  # distance to the plane, m
        self._plane_sel = (row_slope > 0).astype(np.int64)[:, None]  # 1 = ceiling row
        # walls
        wa = world.wall_array()
        self._w_p0 = wa[:, :2]
        self._w_e = wa[:, 2:] - wa[:, :2]
        self._w_len = np.hypot(self._w_e[:, 0], self._w_e[:, 1])
        illum = Illumination(world) if world.lighting == "lights" else None
        self._build_atlas(tex_rng, illum)
        # the physical cameras see the ceiling at 2 cm (small downlights stay round)
        self._maps, self._map_x0, self._map_y0, self._res_plane = _plane_maps(
            world, tex_rng, upsample=1 if cam.is_ideal else 2, illum=illum, d_ref=self._d_ref)
        self._map_h, self._map_w = self._maps.shape[1:]
        self._maps_flat = self._maps.ravel()
        self._sel_offset = self._plane_sel * (self._map_h * self._map_w)
        self.sensor: Sensor | None = None
        if cam.is_ideal:
            # noise bank, cropped at random offsets
            self._pad = 16
            if cam.noise_std > 0:
                self._noise = (self._rng.standard_normal(
                    (noise_bank, cam.height + self._pad, cam.width + self._pad))
                    * cam.noise_std).astype(np.float32)
            else:
                self._noise = None
            self._scale = cam.exposure * cam.gain * world.radiance_scale  # night: < 1
        else:
            night = np.float32(world.radiance_scale)  # the world's light level (night: < 1)
            self._atlas_lin = grey_to_linear(self._atlas_flat) * night
            self._maps_lin = grey_to_linear(self._maps_flat) * night
            self.sensor = Sensor(cam, seed=int(self._rng.integers(2**31)), noise_bank=noise_bank)
            self._warm = cam.ae_warmup_frames == 0 or not cam.auto_exposure
        self._grid_xy: tuple[np.ndarray, np.ndarray] | None = None
        #: the last frame's motion-blur taps (1 = no blur) and exposure (ms)
        self.last_blur_taps = 1

    # -- per-camera precomputation ---------------------------------------------
    def _setup_pinhole(self, cam: CameraSpec) -> None:
        """One ray per pixel of a pinhole with the principal point shifted by the tilt."""
        W, H = cam.width, cam.height
        f = cam.focal_px
        cx = 0.5 * W
        cy = 0.5 * H + f * math.tan(math.radians(cam.tilt_deg))  # horizon row (tilt up -> lower)
        self.horizon_row = cy
        self.grid_size = (W, H)
        #: per column: lateral slope of the ray (+ left), per unit forward distance
        self._col_lat = ((cx - (np.arange(W) + 0.5)) / f).astype(np.float64)
        self._col_dir = None  # rays are (1, lat) per unit forward distance
        #: per row: vertical slope of the ray (+ up), per unit forward distance
        self._row_slope64 = ((cy - (np.arange(H) + 0.5)) / f).astype(np.float64)
        self._row_slope = self._row_slope64.astype(np.float32)
        self._lens_maps = None
        # first-order image motion: forward motion dz moves pixel (x, y) (from the
        # focus of expansion) by (x, y) dz / depth; a yaw dpsi by f (1 + (x/f)^2) dpsi
        x = (np.arange(W) + 0.5 - cx).astype(np.float32)
        y = (np.arange(H) + 0.5 - cy).astype(np.float32)
        self._flow_zoom_x = x[None, :]
        self._flow_zoom_y = y[:, None]
        self._flow_yaw = (f * (1.0 + (x / f) ** 2))[None, :].astype(np.float32)

    def _setup_fisheye(self, cam: CameraSpec) -> None:
        """A cylindrical ray grid (columns uniform in azimuth, rows in elevation) covering
        the fisheye's field, and the maps that remap it through the lens (true pitch)."""
        W, H = cam.width, cam.height
        f = cam.focal_px
        lens = FisheyeLens(f, 0.5 * W, 0.5 * H, cam.k1, cam.k2)
        u, v = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
        rays = pitch_up(lens.unproject(np.stack([u, v], axis=-1)), math.radians(cam.tilt_deg))
        az = np.arctan2(rays[..., 1], rays[..., 0])
        el = np.arctan2(rays[..., 2], np.hypot(rays[..., 0], rays[..., 1]))
        step = 1.0 / f  # rad per grid pixel: the lens's resolution at its centre
        a_max = float(np.abs(az).max()) + 2 * step
        e_max = min(float(el.max()) + 2 * step, math.radians(85.0))
        e_min = max(float(el.min()) - 2 * step, math.radians(-85.0))
        ncol = int(math.ceil(2 * a_max / step))
        nrow = int(math.ceil((e_max - e_min) / step))
        col_az = a_max - (np.arange(ncol) + 0.5) * step  # column 0 looks left
        row_el = e_max - (np.arange(nrow) + 0.5) * step  # row 0 looks up
        self.grid_size = (ncol, nrow)
        self.horizon_row = None
        self._col_lat = None
        self._col_dir = (np.cos(col_az), np.sin(col_az))  # unit rays: distance = range
        self._row_slope64 = np.tan(row_el)
        self._row_slope = self._row_slope64.astype(np.float32)
        self._lens = lens
        self._lens_maps = (((a_max - az) / step - 0.5).astype(np.float32),
                           ((e_max - el) / step - 0.5).astype(np.float32))
        # first-order image motion on the grid: forward motion dz moves a point at
        # azimuth a, elevation e, range r by -f sin(a) dz / r columns and
        # -f sin(e) cos(e) cos(a) dz / r rows; a yaw dpsi by f dpsi columns
        fa = (-f * np.sin(col_az)).astype(np.float32)
        self._flow_zoom_x = fa[None, :]
        self._flow_zoom_y = (-f * (np.sin(row_el) * np.cos(row_el))[:, None]
                             * np.cos(col_az)[None, :]).astype(np.float32)
        self._flow_yaw = np.full((1, ncol), f, dtype=np.float32)

    # -- per-world precomputation --------------------------------------------
    def _build_atlas(self, rng: np.random.Generator, illum: Illumination | None = None) -> None:
        """Every wall piece's texture side by side, doors and distractors painted in;
        with ``illum`` the surfaces (not the emissive lit-boxes and glass
        reflections) are multiplied by their illumination factor. Sets
        ``self._d_ref`` (the irradiance that shows a wall at its albedo)."""
        world = self.world
        texes, offsets = [], []
        off = 0
        for w in world.walls:
            surf = world.end_wall_surface if w.kind == "cap" else world.wall_surface
            # texture coordinate u is measured from p0; seams follow world coords
            u_off = w.p0[0] + w.p0[1]
            tex = _wall_texture(surf, w.length, world.ceiling_m, rng, u_off)
            texes.append(tex)
            offsets.append(off)
            off += tex.shape[1] + 1
        height = max(t.shape[0] for t in texes)
        atlas = np.zeros((height, off), dtype=np.float32)
        for tex, o in zip(texes, offsets):
            atlas[: tex.shape[0], o:o + tex.shape[1]] = tex
        self._tex_width = np.array([t.shape[1] for t in texes], dtype=np.int64)
        self._atlas_offset = np.array(offsets, dtype=np.int64)
        self._d_ref = 0.0
        if illum is None:
            self._paint_features(atlas, offsets, height, world.features)
        else:
            emissive = ("lit-box", "glass")
            self._paint_features(atlas, offsets, height,
                                 [f for f in world.features if f.kind not in emissive])
            direct = [illum.wall(w, t.shape[1], height, _RES_WALL)
                      for w, t in zip(world.walls, texes)]
            side = [d for w, d in zip(world.walls, direct) if w.kind == "side"] or direct
            self._d_ref = float(np.percentile(np.concatenate([d.ravel() for d in side]), 95))
            for d, t, o in zip(direct, texes, offsets):
                atlas[:, o:o + t.shape[1]] *= illum.factor(d, self._d_ref)
            self._paint_features(atlas, offsets, height,
                                 [f for f in world.features if f.kind in emissive])
        np.maximum(atlas, 0.0, out=atlas)
        self._atlas = atlas
        self._atlas_h, self._atlas_w = atlas.shape
        self._atlas_flat = atlas.ravel()

    def _paint_features(self, atlas: np.ndarray, offsets: list[int], height: int,
                        features) -> None:
        """Paint doors and distractors on every wall piece they overlap."""
        world = self.world
        for feat in features:
            centre, along, normal = feature_line(world, feat)
            for k, w in enumerate(world.walls):
                wn = np.array(w.normal)
                if float(wn @ normal) < 0.99:
                    continue
                p0 = np.array(w.p0)
                e = np.array(w.p1) - p0
                L = float(np.hypot(*e))
                if abs(float((centre - p0) @ wn)) > 1e-3:
                    continue  # not on this wall's line
                ue = e / L
                uc = float((centre - p0) @ ue)
                half = 0.5 * feat.width_m
                ua, ub = sorted((uc - half, uc + half))
                ua, ub = max(ua, 0.0), min(ub, L)
                if ub <= ua:
                    continue
                surf = world.end_wall_surface if w.kind == "cap" else world.wall_surface
                o = offsets[k]
                _paint_feature(atlas, o + int(ua * _RES_WALL), o + int(math.ceil(ub * _RES_WALL)),
                               int(feat.z_m * _RES_WALL),
                               min(height, int(math.ceil((feat.z_m + feat.height_m) * _RES_WALL))),
                               feat.kind, surf.effective_albedo, feat.contrast, feat.brightness)

    # -- per frame -------------------------------------------------------------
    def cast_columns(self, x: float, y: float, theta: float) -> tuple[np.ndarray, ...]:
        """Ray-cast every image column against the walls.

        Returns per column: the distance to the wall hit (m; along the optical
        axis for a pinhole, the horizontal range for a fisheye's cylindrical
        grid), the atlas column of the hit, and the world-frame ray direction
        (dx, dy) per metre of that distance.
        """
        c, s = math.cos(theta), math.sin(theta)
        if self._col_dir is None:
            lat = self._col_lat
            dx = c - s * lat  # ray direction per unit forward distance (world frame)
            dy = s + c * lat
        else:
            fx, fy = self._col_dir
            dx = c * fx - s * fy
            dy = s * fx + c * fy
        dist, k, uu = self._intersect(x, y, dx, dy)
        hit = np.isfinite(dist)
        tex_u = np.clip((uu * self._w_len[k] * _RES_WALL).astype(np.int64), 0,
                        self._tex_width[k] - 1)
        atlas_col = np.where(hit, self._atlas_offset[k] + tex_u, 0)
        dist = np.where(hit, dist, 1e6)
        return dist.astype(np.float32), atlas_col, dx, dy

    def _intersect(self, x: float, y: float, dx: np.ndarray, dy: np.ndarray):
        """Rays from (x, y) along (dx, dy) against every wall piece: per ray the distance
        in units of (dx, dy) to the nearest hit (inf: none), the piece hit and where along
        it (0-1)."""
        qx = self._w_p0[:, 0] - x
        qy = self._w_p0[:, 1] - y
        ex, ey = self._w_e[:, 0], self._w_e[:, 1]
        denom = dx[:, None] * ey[None, :] - dy[:, None] * ex[None, :]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / denom
            t = (qx * ey - qy * ex)[None, :] * inv
            u = (qx[None, :] * dy[:, None] - qy[None, :] * dx[:, None]) * inv
        valid = (t > 1e-6) & (u >= 0.0) & (u <= 1.0)
        t = np.where(valid, t, np.inf)
        k = np.argmin(t, axis=1)
        cols = np.arange(t.shape[0])
        return t[cols, k], k, u[cols, k]

    def wall_distances(self, x: float, y: float, theta: float,
                       lateral_slopes: np.ndarray) -> np.ndarray:
        """Distances (m, along the heading ``theta``) from (x, y) to the wall hit by rays
        that go ``lateral_slopes`` metres to the left per metre ahead (a pinhole's columns:
        (cx - u) / f); inf where a ray hits nothing. The geometry's truth for percepts
        (e.g. :func:`lowres_nav.network.floor_model.true_column_rows`)."""
        lat = np.asarray(lateral_slopes, dtype=np.float64)
        c, s = math.cos(theta), math.sin(theta)
        return self._intersect(x, y, c - s * lat, s + c * lat)[0]

    def _sample(self, x: float, y: float, theta: float, atlas: np.ndarray, maps: np.ndarray,
                depth: bool = False):
        """The ray grid's view from a pose, gathered from ``atlas``/``maps`` (flat
        arrays in grey levels or linear radiance); with ``depth`` also each pixel's
        distance (m) to what it sees."""
        cam = self.camera
        dist, atlas_col, dx, dy = self.cast_columns(x, y, theta)
        # wall: height of the hit for every pixel
        z = cam.height_m + self._row_slope[:, None] * dist[None, :]
        is_wall = (z >= 0.0) & (z <= self.world.ceiling_m)
        zi = (z * _RES_WALL).astype(np.int64)
        np.clip(zi, 0, self._atlas_h - 1, out=zi)
        wall = atlas[zi * self._atlas_w + atlas_col[None, :]]
        # floor / ceiling: hit point of each pixel's ray on its plane
        ps = self._plane_s
        res = self._res_plane
        px = ((x - self._map_x0) * res + ps * (dx * res).astype(np.float32)[None, :])
        py = ((y - self._map_y0) * res + ps * (dy * res).astype(np.float32)[None, :])
        ix = np.clip(px.astype(np.int64), 0, self._map_w - 1)
        iy = np.clip(py.astype(np.int64), 0, self._map_h - 1)
        plane = maps[self._sel_offset + iy * self._map_w + ix]
        img = np.where(is_wall, wall, plane)
        if depth:
            return img, np.where(is_wall, dist[None, :], ps)
        return img

    def radiance(self, x: float, y: float, theta: float) -> np.ndarray:
        """Scene radiance (float32 grey levels, not clipped, no noise) seen from a pose,
        on the ray grid (the image itself for a pinhole; a fisheye's cylindrical grid)."""
        return self._sample(x, y, theta, self._atlas_flat, self._maps_flat)

    def linear_radiance(self, x: float, y: float, theta: float, v: float = 0.0,
                        omega: float = 0.0, exposure_ms: float | None = None) -> np.ndarray:
        """Linear scene radiance on the image (float32; 1 = grey 255 at exposure 1), with
        the motion blur of speed ``v`` (m/s) and yaw rate ``omega`` (rad/s) over
        ``exposure_ms`` (default: the camera's current exposure), through the lens."""
        cam = self.camera
        if self.sensor is None and not hasattr(self, "_atlas_lin"):  # ideal: on first use
            night = np.float32(self.world.radiance_scale)
            self._atlas_lin = grey_to_linear(self._atlas_flat) * night
            self._maps_lin = grey_to_linear(self._maps_flat) * night
        atlas, maps = self._atlas_lin, self._maps_lin
        if exposure_ms is None:
            exposure_ms = self.sensor.ae.settings[0] if self.sensor is not None else 0.0
        t = 1e-3 * exposure_ms
        self.last_blur_taps = 1
        if cam.motion_blur and (v or omega) and t > 0:
            img, depth = self._sample(x, y, theta, atlas, maps, depth=True)
            img = self._motion_blur(img, depth, v * t, omega * t)
        else:
            img = self._sample(x, y, theta, atlas, maps)
        if self._lens_maps is not None:
            img = cv2.remap(img, *self._lens_maps, cv2.INTER_LINEAR,
                            borderMode=cv2.BORDER_REPLICATE)
        return glare(img, cam.glare_fraction, cam.glare_px)

    def _motion_blur(self, img: np.ndarray, depth: np.ndarray, dz: float,
                     dpsi: float) -> np.ndarray:
        """Average of the image along each pixel's first-order motion during the exposure.

        ``dz`` m forward and ``dpsi`` rad of yaw (left > 0) over the exposure, centred
        on the pose. The flow is evaluated per pixel (forward motion from the
        pixel's depth, yaw from its column); the image is sampled at K points
        along it (K - 1 = the largest flow in pixels rounded up, at most 8, so
        the taps are at most a pixel apart up to 8 px of blur).
        """
        fx = self._flow_yaw * np.float32(dpsi)
        fy = None
        if dz:
            inv = np.float32(dz) / np.maximum(depth, np.float32(0.05))
            fx = fx + self._flow_zoom_x * inv
            fy = self._flow_zoom_y * inv
        mag2 = fx * fx if fy is None else fx * fx + fy * fy
        peak = math.sqrt(float(mag2.max()))
        if peak < 0.1:
            return img
        taps = min(9, int(math.ceil(peak)) + 1)
        self.last_blur_taps = taps
        if self._grid_xy is None:
            w, h = self.grid_size
            self._grid_xy = tuple(np.meshgrid(np.arange(w, dtype=np.float32),
                                              np.arange(h, dtype=np.float32)))
        gx, gy = self._grid_xy
        fx = np.broadcast_to(fx, img.shape)
        fy = np.zeros_like(img) if fy is None else np.broadcast_to(fy, img.shape)
        acc = np.zeros_like(img)
        for k in range(taps):
            phi = np.float32(k / (taps - 1) - 0.5)
            if phi == 0:
                acc += img
                continue
            acc += cv2.remap(img, gx + phi * fx, gy + phi * fy,
                             cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        acc *= np.float32(1.0 / taps)
        return acc

    def render(self, x: float, y: float, theta: float, v: float = 0.0,
               omega: float = 0.0) -> np.ndarray:
        """Camera image (uint8, height x width) from position (m) and heading (rad);
        ``v`` (m/s) and ``omega`` (rad/s) blur a physical camera's frame."""
        if self.sensor is None:
            return self._render_ideal(x, y, theta)
        if not self._warm:  # the camera streamed before the robot started
            self.sensor.warm_up(self.linear_radiance(x, y, theta), self.camera.ae_warmup_frames)
            self._warm = True
        return self.sensor.capture(self.linear_radiance(x, y, theta, v, omega))

    def _render_ideal(self, x: float, y: float, theta: float) -> np.ndarray:
        """The original renderer: scale, glare above 255, Gaussian noise, clip."""
        cam = self.camera
        img = self.radiance(x, y, theta)
        if self._lens_maps is not None:
            img = cv2.remap(img, *self._lens_maps, cv2.INTER_LINEAR,
                            borderMode=cv2.BORDER_REPLICATE)
        if self._scale != 1.0:
            img *= self._scale
        if cam.bloom_px > 0 and cam.bloom_gain > 0:
            excess = np.maximum(img - 255.0, 0.0)
            if excess.any():
                glow = cv2.GaussianBlur(excess, (0, 0), cam.bloom_px)
                img += cam.bloom_gain * glow
        if self._noise is not None:
            b = int(self._rng.integers(len(self._noise)))
            oy, ox = (int(v) for v in self._rng.integers(self._pad, size=2))
            img += self._noise[b, oy:oy + cam.height, ox:ox + cam.width]
        np.clip(img, 0.0, 255.0, out=img)
        return img.astype(np.uint8)


def benchmark(world: World | str = "straight", frames: int = 300, seed: int = 0,
              camera: CameraSpec | str | None = None, rate_hz: float = 30.0) -> dict:
    """Render ``frames`` frames along the corridor on one core; returns fps and ms/frame.

    The camera moves 1 cm and turns 1 mrad a frame (0.3 m/s, 0.03 rad/s at
    ``rate_hz``), so the motion blur of a physical camera is exercised.
    """
    from .world import load_world

    if isinstance(world, str):
        world = load_world(world)
    r = Renderer(world, camera=camera, seed=seed)
    x0, y0, th = world.start_pose
    v, omega = 0.01 * rate_hz, 0.001 * rate_hz
    r.render(x0, y0, th)  # warm-up
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)  # one core (numpy here is single-threaded anyway)
    try:
        start = time.perf_counter()
        for i in range(frames):
            r.render(x0 + 0.01 * i * math.cos(th), y0 + 0.01 * i * math.sin(th), th + 0.001 * i,
                     v, omega)
        elapsed = time.perf_counter() - start
    finally:
        cv2.setNumThreads(threads)
    return {"world": world.name, "camera": r.camera.profile, "frames": frames,
            "width": r.camera.width, "height": r.camera.height, "seconds": elapsed,
            "fps": frames / elapsed, "ms_per_frame": 1000.0 * elapsed / frames}
