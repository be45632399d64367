"""Rendering: a top-down raster of the scene in world-anchored tiles, and a 170 deg pseudo-camera.

The ground is rasterised lazily into TILE_M x TILE_M tiles (a colour code and an obstacle id per
5 cm cell) and cached. The code packs the material, the texture level and the shade into a byte;
colours are looked up only for the pixels the camera samples. The tiles within view of the robot
sit in a toroidal 4 x 4-tile window: tile (tx, ty) lives in slot (tx mod 4, ty mod 4), so moving on
copies in only the new tiles and a world cell is found with a bitwise and.

The camera is an equidistant cylindrical (equirectangular) projection: column = azimuth, row =
elevation, both linear in angle, so 192 columns span 170 deg and 96 rows span 85 deg. A pinhole
cannot show 170 deg. Because rows are elevations, every pixel of a row sees the flat ground at the
same distance, so ground sampling is an outer product; obstacles are ray-cast per column and
drawn between their bottom and top heights, so they stand up in the image.
"""

import ctypes
import functools
import math
import os
import warnings
from pathlib import Path

import cv2
import numpy as np

from land import native
from land.spec import CAMERA_FOV_DEG, IMAGE_HEIGHT, IMAGE_WIDTH

from . import scene as S

RES = 0.05  # m per raster cell
TILE_PX = 256
TILE_M = TILE_PX * RES
WINDOW_TILES = 4
WRAP = WINDOW_TILES * TILE_PX - 1  # window side is a power of two: cell -> slot is `& WRAP`
SHIFT = (WRAP + 1).bit_length() - 1  # row stride as a shift
OFFSET_PX = 2**20  # keeps raster coordinates positive, so truncation is floor
LEVELS = 16  # texture brightness levels in the colour lookup table
CAMERA_HEIGHT = 0.30  # m above the ground
CAMERA_FORWARD = 0.20  # m ahead of the robot's centre
CAMERA_TOP_ELEVATION = 12.0  # deg, elevation of the image's top row
CAMERA_VFOV_DEG = 60.0  # rows span +12 to -48 deg: more rows for the ground 1-15 m ahead
FOG_LEVELS = 32
VIEW_M = 15.0  # ground and obstacles farther than this fade into haze
REACH_M = VIEW_M + CAMERA_FORWARD + 2 * RES  # farthest cell the camera samples


@functools.lru_cache(maxsize=64)  # every texture (texture_seed % 64): 17 MB
def _noise(seed: int, size: int = 256) -> np.ndarray:
    """World-anchored, tileable texture in [0, LEVELS): blotches plus fine grain."""
    rng = np.random.default_rng(seed)
    total = np.zeros((size, size), np.float32)
    for cells, weight in [(4, 0.5), (16, 0.3), (size, 0.25)]:
        coarse = rng.standard_normal((cells, cells)).astype(np.float32)
        tiled = np.tile(coarse, (3, 3))  # wrap so the texture tiles seamlessly
        up = cv2.resize(tiled, (3 * size, 3 * size), interpolation=cv2.INTER_CUBIC)[size:2 * size, size:2 * size]
        total += weight * up / (up.std() + 1e-6)
    total = (total - total.mean()) / (total.std() + 1e-6)
    level = np.clip((total * 2.6 + LEVELS / 2), 0, LEVELS - 1).astype(np.uint8)
    return np.pad(level, ((0, TILE_PX), (0, TILE_PX)), mode="wrap")  # any tile is one slice


MATERIAL_SHIFT = (2 * LEVELS).bit_length() - 1  # material = code >> MATERIAL_SHIFT


def _colour_table(style: S.Style) -> np.ndarray:
    """Code -> packed RGBA uint32, code = material * 2 * LEVELS + level * 2 + shaded (fits a byte)."""
    base = {
        S.LAWN: (style.grass, 0.55),
        S.SIDEWALK: (style.sidewalk, 0.12),
        S.DRIVEWAY: (style.driveway, 0.16),
        S.APRON: (style.driveway, 0.16),
        S.STRIP: (style.strip, 0.45),
        S.CURB: (style.curb, 0.10),
        S.STREET: (style.asphalt, 0.22),
        S.MARKING: (np.array([225, 200, 70.0]), 0.1),
    }
    table = np.zeros((len(base), LEVELS, 2, 4), np.uint8)
    levels = (np.arange(LEVELS) - LEVELS / 2 + 0.5) / (LEVELS / 2)
    for m, (colour, amp) in base.items():
        for shaded, factor in [(0, 1.0), (1, 0.55)]:
            rgb = colour[None, :] * (1 + amp * levels[:, None]) * style.brightness * factor
            table[m, :, shaded, :3] = np.clip(rgb, 0, 255)
    table[..., 3] = 255
    lut = np.zeros((256, 4), np.uint8)
    lut[: table.size // 4] = table.reshape(-1, 4)
    return lut.view(np.uint32)[:, 0]


class GroundMap:
    """The scene's ground, rasterised on demand into cached tiles."""

    def __init__(self, scene: S.Scene, max_tiles: int = 256):
        self.scene = scene
        self.noise = _noise(scene.style.texture_seed % 64)  # 64 textures, shared between scenes
        self.lut = _colour_table(scene.style)
        self.tiles: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}
        self.max_tiles = max_tiles
        self.window_key = None
        self.window_pose = None
        w, sc = scene.width, scene
        # Lateral bands drawn as thick polylines along the centreline: (material, offset, width).
        self.bands = [
            (S.STREET, -(w / 2 + sc.strip + sc.curb + sc.street / 2), sc.street),
            (S.MARKING, -(w / 2 + sc.strip + sc.curb + 3.3), 0.12),
            (S.CURB, -(w / 2 + sc.strip + sc.curb / 2), sc.curb),
        ]
        if sc.strip > 0:
            self.bands.append((S.STRIP, -(w / 2 + sc.strip / 2), sc.strip))
        self.margin = w / 2 + sc.strip + sc.curb + sc.street + 1.0
        self.normals = sc.normal(np.arange(len(sc.xy)))
        self.win = [np.zeros((WRAP + 1, WRAP + 1), t) for t in (np.uint8, np.uint16)]  # code, obstacle id
        self.slot_owner: dict[tuple[int, int], tuple[int, int]] = {}
        street_edge = -(w / 2 + sc.strip + sc.curb)
        self.driveways = [(scene.driveway_quad(k, street_edge, far), scene.driveway_quad(k, street_edge, -w / 2))
                          for k, (_, _, far) in enumerate(scene.driveways)]  # (whole, apron by the street)
        quads = [whole for whole, _ in self.driveways]
        self.footprints = [o.polygon() for o in scene.obstacles]
        self._bounds = {name: _bounds(polys) for name, polys in [
            ("obstacles", self.footprints), ("driveways", quads), ("shadows", scene.shadows)]}
        self.path_x, self.path_y = np.ascontiguousarray(sc.xy[:, 0]), np.ascontiguousarray(sc.xy[:, 1])

    def material_rgb(self, material: int) -> np.ndarray:
        """The mid-texture, unshaded colour of a ground material (RGB)."""
        code = material * 2 * LEVELS + LEVELS  # level LEVELS // 2, not shaded
        return self.lut[code: code + 1].view(np.uint8)[:3].astype(int)

    # --- tiles -------------------------------------------------------------------------------
    def _px(self, xy: np.ndarray, origin: np.ndarray) -> np.ndarray:
        """World points -> fixed-point (4 fractional bits) raster coordinates for cv2 drawing."""
        return np.round((np.asarray(xy) - origin) / RES * 16).astype(np.int32)

    def _tile(self, key: tuple[int, int]):
        if key in self.tiles:
            return self.tiles[key]
        if len(self.tiles) >= self.max_tiles:
            self.tiles.pop(next(iter(self.tiles)))
        origin = np.array(key, float) * TILE_M
        lo, hi = origin - self.margin, origin + TILE_M + self.margin
        sc = self.scene
        material = np.full((TILE_PX, TILE_PX), S.LAWN, np.uint8)
        near = (self.path_x > lo[0]) & (self.path_x < hi[0]) & (self.path_y > lo[1]) & (self.path_y < hi[1])
        runs = _runs(near)
        normals = self.normals

        def polyline(offset, width, value, target):
            for a, b in runs:
                pts = self._px(sc.xy[a:b] + offset * normals[a:b], origin)
                cv2.polylines(target, [pts], False, int(value), max(1, int(round(width / RES))), cv2.LINE_8, 4)

        for m, offset, width in self.bands:
            polyline(offset, width, m, material)
        box_lo, box_hi = origin - 1, origin + TILE_M + 1
        driveways = self._overlapping("driveways", box_lo, box_hi)
        for k in driveways:
            whole, apron = self.driveways[k]
            cv2.fillPoly(material, [self._px(whole, origin)], S.DRIVEWAY, cv2.LINE_8, 4)
            cv2.fillPoly(material, [self._px(apron, origin)], S.APRON, cv2.LINE_8, 4)
        polyline(0.0, sc.width, S.SIDEWALK, material)

        # Texture level per cell, world-anchored so it never swims; joints darken the sidewalk.
        period = self.noise.shape[0] - TILE_PX
        r0, c0 = (key[1] * TILE_PX) % period, (key[0] * TILE_PX) % period
        level = self.noise[r0: r0 + TILE_PX, c0: c0 + TILE_PX].copy()
        joints = np.zeros_like(material)
        spacing = max(1, int(round(sc.style.joint_spacing / S.PATH_DS)))
        at = np.concatenate([np.arange(a - a % spacing, b, spacing) for a, b in runs] + [np.zeros(0, int)])
        ends = sc.xy[at, None] + np.array([-sc.width / 2, sc.width / 2])[None, :, None] * normals[at, None]
        cv2.polylines(joints, list(self._px(ends, origin)), False, 1, 1, cv2.LINE_8, 4)
        seams = []  # the sidewalk's edges where a driveway meets it
        for k in driveways:
            i0, i1, _ = sc.driveways[k]
            for n in (-sc.width / 2, sc.width / 2):
                seams.append(self._px(sc.xy[i0:i1 + 1] + n * normals[i0:i1 + 1], origin))
        if seams:
            cv2.polylines(joints, seams, False, 1, 1, cv2.LINE_8, 4)
        paved = (material - np.uint8(S.SIDEWALK)) <= S.APRON - S.SIDEWALK  # sidewalk, driveway, apron (lawn wraps)
        level[joints.view(bool) & paved] = 1  # joints holds 0 or 1
        shade = np.zeros_like(material)
        shadows = [self._px(sc.shadows[k], origin) for k in self._overlapping("shadows", box_lo, box_hi)]
        if shadows:
            cv2.fillPoly(shade, shadows, 1, cv2.LINE_8, 4)
        obstacle = np.zeros((TILE_PX, TILE_PX), np.uint16)
        for k in self._overlapping("obstacles", box_lo, box_hi):
            o = sc.obstacles[k]
            if o.is_circle:
                centre = tuple(self._px(o.center, origin))
                cv2.circle(obstacle, centre, int(o.size[0] / RES * 16), int(k) + 1, -1, cv2.LINE_8, 4)
            else:
                cv2.fillPoly(obstacle, [self._px(self.footprints[k], origin)], int(k) + 1, cv2.LINE_8, 4)
        code = material * np.uint8(2 * LEVELS) + level * np.uint8(2) + shade  # < 256 by construction
        self.tiles[key] = (code, obstacle)
        return self.tiles[key]

    def _overlapping(self, name: str, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Indices of the primitives whose bounding boxes overlap the box [lo, hi]."""
        (lo_x, lo_y), (hi_x, hi_y) = self._bounds[name]
        return np.flatnonzero((hi_x > lo[0]) & (hi_y > lo[1]) & (lo_x < hi[0]) & (lo_y < hi[1]))

    def window(self, xy, yaw: float | None = None) -> list[np.ndarray]:
        """[colour code uint8, obstacle id uint16]: toroidal buffers holding every tile in view.

        With a heading, only the half-disc the camera sees (and the robot's own cell) is loaded.
        """
        x, y = xy
        if (x, y, yaw) == self.window_pose:  # a step asks again for the pose the camera just saw
            return self.win
        self.window_pose = (x, y, yaw)
        reach = REACH_M
        if yaw is None:
            lo_x, lo_y, hi_x, hi_y = x - reach, y - reach, x + reach, y + reach
        else:
            c, s = math.cos(yaw), math.sin(yaw)
            back = 1.0  # the robot's footprint, behind the camera
            lo_x = x + min(-back * c, -reach * abs(s), reach * c)
            hi_x = x + max(-back * c, reach * abs(s), reach * c)
            lo_y = y + min(-back * s, -reach * abs(c), reach * s)
            hi_y = y + max(-back * s, reach * abs(c), reach * s)
        span = (int(lo_x // TILE_M), int(lo_y // TILE_M), int(hi_x // TILE_M), int(hi_y // TILE_M))
        if span != self.window_key:
            for ty in range(span[1], span[3] + 1):
                for tx in range(span[0], span[2] + 1):
                    slot = (tx % WINDOW_TILES, ty % WINDOW_TILES)
                    if self.slot_owner.get(slot) != (tx, ty):
                        rows = slice(slot[1] * TILE_PX, (slot[1] + 1) * TILE_PX)
                        cols = slice(slot[0] * TILE_PX, (slot[0] + 1) * TILE_PX)
                        for layer, tile in zip(self.win, self._tile((tx, ty))):
                            layer[rows, cols] = tile
                        self.slot_owner[slot] = (tx, ty)
            self.window_key = span
        return self.win

    def material_at(self, xy) -> int:
        """The ground material under a point (which must lie in the current window)."""
        x, y = xy
        return int(self.win[0][(int(y / RES) + OFFSET_PX) & WRAP, (int(x / RES) + OFFSET_PX) & WRAP]) >> MATERIAL_SHIFT


KERNEL = Path(__file__).with_name("render_kernel.c")
_P, _L = ctypes.c_void_p, ctypes.c_long


@functools.cache
def kernel() -> ctypes.CDLL | None:
    """render_kernel.c, built once per machine (land/native.py), or None: where it cannot be built (one
    warning) or where SIM2D_NUMPY_RENDER=1 asks for the numpy path. Both draw the same images bit for
    bit; the kernel does less work (each ray stops at its first obstacle) in one pass."""
    if os.environ.get("SIM2D_NUMPY_RENDER") == "1":
        return None
    try:  # no -ffast-math, no fused multiply-add: numpy's rounding, step by step
        lib, _ = native.build(KERNEL, ["-O3", "-shared", "-fPIC", "-ffp-contract=off"], (["-march=native"], []))
    except native.BuildError as e:
        warnings.warn(f"{e}: the camera renders with numpy (the same images, slower)", stacklevel=2)
        return None
    lib.render_frame.argtypes = [_P, _P, _L, _L, _P, _P, _L, _L, _P, _P, _L, ctypes.c_float, ctypes.c_float,
                                 _P, _L, _L, _P, ctypes.c_double, _P, _P, _L, _P, _P, _P]
    lib.render_frame.restype = None
    return lib


def _bounds(polygons: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Bounding boxes as ((min x, min y), (max x, max y)), each a contiguous array over the polygons."""
    if not polygons:
        return np.zeros((2, 0)), np.zeros((2, 0))
    return np.array([p.min(0) for p in polygons]).T.copy(), np.array([p.max(0) for p in polygons]).T.copy()


def _pack(rgb: np.ndarray) -> np.ndarray:
    """RGB floats (..., 3) -> packed little-endian RGBA uint32 (...)."""
    rgba = np.concatenate([np.clip(rgb, 0, 255), np.full(rgb.shape[:-1] + (1,), 255.0)], -1).astype(np.uint8)
    return rgba.view(np.uint32)[..., 0]


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Contiguous True runs of a boolean array, each padded by one sample on both sides."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    return [(max(0, a - 1), min(len(mask), b + 1)) for a, b in zip(edges[::2], edges[1::2])]


class Camera:
    """The front camera: 170 x 85 deg equirectangular, 0.3 m above the ground."""

    def __init__(self, ground: GroundMap):
        self.ground = ground
        style = ground.scene.style
        self.step = np.radians(CAMERA_FOV_DEG) / IMAGE_WIDTH  # rad per column
        self.step_v = np.radians(CAMERA_VFOV_DEG) / IMAGE_HEIGHT  # rad per row
        self.azimuth = (IMAGE_WIDTH / 2 - 0.5 - np.arange(IMAGE_WIDTH)) * self.step  # left is positive
        self.elevation = np.radians(CAMERA_TOP_ELEVATION) - (np.arange(IMAGE_HEIGHT) + 0.5) * self.step_v
        self.horizon = int(np.searchsorted(-self.elevation, 0.0))  # first row below the horizon
        below = self.elevation[self.horizon:]
        ground_dist = CAMERA_HEIGHT / np.tan(-below)  # per row, flat ground
        self.neg_tan = -np.tan(self.elevation)  # increasing down the image, for searchsorted
        self.columns = np.arange(IMAGE_WIDTH)
        near = ground_dist <= VIEW_M
        self.first_ground_row = self.horizon + int(np.argmax(near))
        self.ground_dist = ground_dist[near].astype(np.float32)
        self.ray = _ray_samples().astype(np.float32)
        self.distances = np.concatenate([self.ground_dist, self.ray])[:, None]
        # Sky and haze, with this scene's lighting.
        t = np.clip(np.arange(IMAGE_HEIGHT) / max(1, self.horizon), 0, 1)[:, None]
        sky = (1 - t) * style.sky_top + t * style.sky_horizon
        self.haze = np.clip(style.sky_horizon * 0.85 * style.brightness, 0, 255)
        sky[self.horizon:] = self.haze
        self.sky = np.repeat(_pack(sky)[:, None], IMAGE_WIDTH, 1)
        obs = ground.scene.obstacles
        self.ob_heights = np.array([(0.0, 0.0, 0.0)] + [(o.top, o.split, o.bottom) for o in obs])
        # Packed obstacle colours per distance-fog level: (obstacles + 1, FOG_LEVELS).
        self.fog_scale = FOG_LEVELS / VIEW_M
        fog = np.clip((np.arange(FOG_LEVELS) / self.fog_scale - 6.0) / (VIEW_M - 6.0), 0, 0.8)[None, :, None]

        def faded(colours):
            rgb = np.clip(np.array([[0, 0, 0]] + colours, float) * style.brightness, 0, 255)[:, None]
            return _pack(rgb * (1 - fog) + self.haze * fog)

        # (obstacles + 1, 2, FOG_LEVELS): above the split (roofs, car bodies ...), then below it.
        self.ob_colours = np.stack([faded([o.color_top for o in obs]), faded([o.color for o in obs])], 1)
        self.ray_fog = np.minimum((self.ray * self.fog_scale).astype(np.int32), FOG_LEVELS - 1)  # per ray sample
        self.glare = _glare_template(self, style)
        self.kernel = kernel()
        if self.kernel is not None:  # the kernel's inputs that stay fixed for this scene (kept alive here)
            self.workspace = np.empty_like(self.sky)
            fixed = [ground.win[0], ground.win[1], ground.lut, self.distances, self.sky, self.neg_tan,
                     self.ob_heights, self.ob_colours, self.ray_fog]
            assert all(a.flags.c_contiguous for a in fixed) and self.ob_colours.dtype == np.uint32
            n, m = len(self.ground_dist), len(self.ray)
            assert self.first_ground_row + n == IMAGE_HEIGHT  # the ground rows reach the image's bottom
            self.head = (WRAP, SHIFT, ground.lut.ctypes.data, self.distances.ctypes.data, n, m)
            self.tail = (self.sky.ctypes.data, IMAGE_HEIGHT, self.first_ground_row, self.neg_tan.ctypes.data,
                         CAMERA_HEIGHT, self.ob_heights.ctypes.data, self.ob_colours.ctypes.data, FOG_LEVELS,
                         self.ray_fog.ctypes.data, self.workspace.ctypes.data)

    def render(self, x: float, y: float, yaw: float) -> np.ndarray:
        """The 96 x 192 RGB image from the robot at (x, y) heading yaw."""
        code, obstacle = self.ground.window((x, y), yaw)
        cx = np.float32((x + CAMERA_FORWARD * np.cos(yaw)) / RES + OFFSET_PX)
        cy = np.float32((y + CAMERA_FORWARD * np.sin(yaw)) / RES + OFFSET_PX)
        cos_a = (np.cos(self.azimuth + yaw) / RES).astype(np.float32)
        sin_a = (np.sin(self.azimuth + yaw) / RES).astype(np.float32)
        # A fresh array every time: callers keep frames (the recorder buffers them for seconds).
        out = np.empty((IMAGE_HEIGHT, IMAGE_WIDTH, 3), np.uint8)
        if self.kernel is not None:
            self.kernel.render_frame(code.ctypes.data, obstacle.ctypes.data, *self.head, cos_a.ctypes.data,
                                     sin_a.ctypes.data, IMAGE_WIDTH, cx, cy, *self.tail, out.ctypes.data)
        else:
            self._render_numpy(code, obstacle, cx, cy, cos_a, sin_a, out)
        if self.glare is not None:
            self._add_glare(out, yaw)
        return out

    def _render_numpy(self, code, obstacle, cx, cy, cos_a, sin_a, out) -> None:
        """render_kernel.c's work in numpy: where no C compiler is at hand, the same image into out."""
        img = self.sky.copy()  # (96, 192) packed RGBA
        # One set of raster indices for both the ground rows (every pixel of a row sees the flat
        # ground at the same distance) and the obstacle rays (samples along each column's azimuth).
        d = self.distances
        flat = (((cy + d * sin_a).astype(np.int32) & WRAP) << SHIFT) | ((cx + d * cos_a).astype(np.int32) & WRAP)
        n = len(self.ground_dist)
        img[self.first_ground_row:] = np.take(self.ground.lut, np.take(code.ravel(), flat[:n]))  # np.take: 2x []
        # Obstacles: the first one along each column's ray, drawn between its bottom and top.
        ids = np.take(obstacle.ravel(), flat[n:].T)  # (column, sample along its ray): argmax runs along rows
        first = (ids > 0).argmax(axis=1)
        k = ids[self.columns, first]  # 0 where the column sees no obstacle: an empty row range
        dist = self.ray[first]
        # Rows whose ray passes the obstacle between its bottom and top (tan(el) = (z - h) / dist).
        top, split, bottom = np.searchsorted(self.neg_tan, (CAMERA_HEIGHT - self.ob_heights[k]) / dist[:, None]).T
        split = np.clip(split, top, bottom)
        colours = self.ob_colours[k, :, self.ray_fog[first]]  # (column, upper | lower)
        _paint_runs(img, np.concatenate([top, split]), np.concatenate([split, bottom]), colours.T.ravel())
        cv2.mixChannels([img.view(np.uint8).reshape(IMAGE_HEIGHT, IMAGE_WIDTH, 4)], [out], [0, 0, 1, 1, 2, 2])

    def _add_glare(self, img: np.ndarray, yaw: float) -> None:
        """The sun's bloom added to img in place, where the sun is in view."""
        rel = (self.ground.scene.style.sun_azimuth - yaw + np.pi) % (2 * np.pi) - np.pi
        centre = IMAGE_WIDTH / 2 - 0.5 - rel / self.step  # sun column, may lie outside the image
        start = int(round(IMAGE_WIDTH - centre))
        if 0 <= start <= self.glare.shape[1] - IMAGE_WIDTH:
            cv2.add(img, self.glare[:, start: start + IMAGE_WIDTH], dst=img)

    def project(self, points_robot: np.ndarray) -> np.ndarray:
        """Ground points in the robot frame (N, 2) -> pixel (u, v), for drawing planned paths."""
        rel = points_robot - np.array([CAMERA_FORWARD, 0.0])
        az = np.arctan2(rel[:, 1], rel[:, 0])
        el = -np.arctan2(CAMERA_HEIGHT, np.linalg.norm(rel, axis=1))
        u = IMAGE_WIDTH / 2 - 0.5 - az / self.step
        v = (np.radians(CAMERA_TOP_ELEVATION) - el) / self.step_v - 0.5
        return np.stack([u, v], 1)


def _paint_runs(img: np.ndarray, start: np.ndarray, stop: np.ndarray, value: np.ndarray) -> None:
    """img[start[j]:stop[j], j % width] = value[j] for every run j (runs of one column in order), in one
    scatter."""
    length = stop - start
    total = int(length.sum())
    if total == 0:
        return
    width = img.shape[1]
    before = np.cumsum(length) - length  # pixels painted by earlier runs
    base = start * width + np.arange(len(start)) % width - before * width
    flat = np.repeat(base, length) + np.arange(total) * width
    img.ravel()[flat] = np.repeat(value, length)


def _ray_samples() -> np.ndarray:
    """Distances along each column's ray: 5 cm apart near the robot, sparser far away."""
    r, out = 0.15, []
    while r < VIEW_M:
        out.append(r)
        r += 0.05 + 0.045 * r
    return np.array(out)


def _glare_template(cam: Camera, style: S.Style):
    """A low sun: a bright bloom with a streak, twice the image wide so it can slide with yaw."""
    if style.glare <= 0:
        return None
    sun_row = max(2, cam.horizon - 8)
    rr, cc = np.mgrid[0:IMAGE_HEIGHT, 0: 2 * IMAGE_WIDTH].astype(np.float32)
    dist2 = (rr - sun_row) ** 2 + (cc - IMAGE_WIDTH) ** 2
    bloom = 255 * style.glare * (np.exp(-dist2 / (2 * 14**2)) + 0.35 * np.exp(-dist2 / (2 * 60**2)))
    streak = 120 * style.glare * np.exp(-((cc - IMAGE_WIDTH) ** 2) / (2 * 3.0**2)) * (rr > sun_row)
    glare = np.clip(bloom + streak, 0, 255).astype(np.uint8)
    return np.repeat(glare[..., None], 3, axis=2)


def top_down(ground: GroundMap, x: float, y: float, yaw: float, size_m: float = 16.0, px: int = 256) -> np.ndarray:
    """A north-up map around the robot, obstacles painted, the robot drawn as its footprint."""
    code, obstacle = ground.window((x, y))
    half = int(min(size_m / 2, REACH_M) / RES)
    rows = (int(y / RES) + OFFSET_PX + np.arange(-half, half)) & WRAP
    cols = (int(x / RES) + OFFSET_PX + np.arange(-half, half)) & WRAP
    colour = ground.lut[code[np.ix_(rows, cols)]]
    crop = colour.view(np.uint8).reshape(2 * half, 2 * half, 4)[..., :3].copy()
    ob = obstacle[np.ix_(rows, cols)]
    if ob.any():
        tops = np.array([[0, 0, 0]] + [o.color_top for o in ground.scene.obstacles], np.uint8)
        crop[ob > 0] = tops[ob[ob > 0]]
    crop = np.ascontiguousarray(crop[::-1])  # north up
    img = cv2.resize(crop, (px, px), interpolation=cv2.INTER_NEAREST)
    corners = S.Obstacle(kind="robot", center=(x, y), size=(S.ROBOT_LENGTH, S.ROBOT_WIDTH), angle=yaw, bottom=0,
                         top=0, color=(0, 0, 0), color_top=(0, 0, 0), split=0, solid=True).polygon()
    to_px = world_to_top_down(x, y, size_m, px)
    cv2.fillPoly(img, [np.round(to_px(corners)).astype(np.int32)], (250, 80, 20))
    nose = to_px(np.array([[x, y], [x + 0.6 * np.cos(yaw), y + 0.6 * np.sin(yaw)]]))
    cv2.line(img, *map(tuple, np.round(nose).astype(int)), (255, 255, 255), 2)
    return img


def world_to_top_down(x: float, y: float, size_m: float = 16.0, px: int = 256):
    """The mapping from world points (N, 2) to pixels of `top_down` centred at (x, y)."""
    scale = px / size_m

    def to_px(points: np.ndarray) -> np.ndarray:
        rel = np.asarray(points) - np.array([x, y])
        return np.stack([px / 2 + rel[:, 0] * scale, px / 2 - rel[:, 1] * scale], 1)

    return to_px
