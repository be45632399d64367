"""Procedural sidewalk scenes, generated from an integer seed.

A scene is a long continuous sidewalk: a centreline made of straight runs, gentle curves and sharp
left turns (the sidewalk going round a block corner), the street on its right behind a curb, and on
its left lawns, hedges, trees and houses with driveways that cross the sidewalk from the street.
Obstacles stand on or over the sidewalk, always leaving a gap the robot fits through.

Everything is in metres, world frame, x forward at the start, y to the left. Seeds at or above
TEST_SEED_BASE are the never-before-seen test sidewalks: new layouts, with colours drawn from
held-out bands of the colour ramps (see `_style`).
"""

from dataclasses import dataclass, field

import numpy as np

TEST_SEED_BASE = 100_000
SCENE_LENGTH = 250.0  # m, one block: each scene has its own colours, so more scenes per km teach more of them
PATH_DS = 0.25  # centreline sample spacing (m)
ROBOT_LENGTH, ROBOT_WIDTH, ROBOT_HEIGHT = 0.50, 0.43, 0.40  # Clearpath Jackal
MIN_GAP = ROBOT_WIDTH + 0.40  # free sidewalk width every obstacle leaves

# Ground materials, as drawn into the material raster; the monitor reads them.
LAWN, SIDEWALK, DRIVEWAY, APRON, STRIP, CURB, STREET, MARKING = range(8)


@dataclass
class Obstacle:
    kind: str  # bicycle, bin, bush, foliage, car, pole, hedge, house, trunk, canopy
    center: tuple[float, float]
    size: tuple[float, float]  # (radius, 0) for circles, (length, width) for boxes
    angle: float  # box orientation (rad)
    bottom: float  # lowest point above the ground (m): > 0 for foliage hanging over the sidewalk
    top: float
    color: tuple[int, int, int]  # RGB, lower part
    color_top: tuple[int, int, int]  # RGB above `split` (roofs, tyres vs body ...)
    split: float
    solid: bool  # collides with the robot (low enough to hit it)

    @property
    def is_circle(self) -> bool:
        return self.size[1] == 0.0

    def polygon(self) -> np.ndarray:
        """Footprint corners (4, 2) of a box, or a 12-gon approximating a circle."""
        if self.is_circle:
            t = np.linspace(0, 2 * np.pi, 12, endpoint=False)
            return np.asarray(self.center) + self.size[0] * np.stack([np.cos(t), np.sin(t)], 1)
        hl, hw = self.size[0] / 2, self.size[1] / 2
        c, s = np.cos(self.angle), np.sin(self.angle)
        corners = np.array([[hl, hw], [-hl, hw], [-hl, -hw], [hl, -hw]])
        return np.asarray(self.center) + corners @ np.array([[c, s], [-s, c]])

    def radius_bound(self) -> float:
        return self.size[0] if self.is_circle else 0.5 * float(np.hypot(*self.size))


@dataclass
class Style:
    """Colours, lighting and layout densities of one scene."""

    sidewalk: np.ndarray
    driveway: np.ndarray
    grass: np.ndarray
    asphalt: np.ndarray
    curb: np.ndarray
    strip: np.ndarray
    sky_top: np.ndarray
    sky_horizon: np.ndarray
    joint_spacing: float  # sidewalk expansion joints (m); driveways have none
    texture_seed: int
    brightness: float
    shadow_density: float  # tree shadows per 10 m of path
    sun_azimuth: float  # world angle of the sun (rad), for glare
    glare: float  # 0: overcast, 1: strong low sun in the camera
    obstacle_every: tuple[float, float]  # spacing range between sidewalk obstacles (m)
    driveway_every: tuple[float, float]  # lot width range (m)
    hedge_fraction: float  # share of the lawn edge lined by hedges


@dataclass
class Scene:
    seed: int
    style: Style
    width: float  # sidewalk width (m)
    strip: float  # grass strip between sidewalk and curb (m), 0 for none
    curb: float
    street: float
    xy: np.ndarray  # (M, 2) centreline samples
    heading: np.ndarray  # (M,)
    driveways: list[tuple[int, int, float]] = field(default_factory=list)  # (first, last sample, far n)
    obstacles: list[Obstacle] = field(default_factory=list)
    shadows: list[np.ndarray] = field(default_factory=list)  # polygons darkening the ground

    @property
    def length(self) -> float:
        return PATH_DS * (len(self.xy) - 1)

    def normal(self, i) -> np.ndarray:
        """Unit vector to the left of the centreline at sample i (the lawn side)."""
        h = self.heading[i]
        if np.ndim(h) == 0:  # one sample (the common case while generating): no stacking
            return np.array([-np.sin(h), np.cos(h)])
        return np.stack([-np.sin(h), np.cos(h)], -1)

    def point(self, s: float, n: float) -> np.ndarray:
        """World point at arc length s and lateral offset n (left positive)."""
        i = min(max(round(s / PATH_DS), 0), len(self.xy) - 1)
        return self.xy[i] + n * self.normal(i)

    def project(self, xy, hint: int | None = None, window: int = 80) -> tuple[int, float, float]:
        """Nearest centreline sample to a point: (index, arc length s, signed lateral offset n)."""
        lo, hi = (0, len(self.xy)) if hint is None else (max(0, hint - window), min(len(self.xy), hint + window))
        d = self.xy[lo:hi] - np.asarray(xy)
        i = lo + int(np.argmin(np.einsum("ij,ij->i", d, d)))
        rel = np.asarray(xy) - self.xy[i]
        h = self.heading[i]
        along = rel[0] * np.cos(h) + rel[1] * np.sin(h)
        n = -rel[0] * np.sin(h) + rel[1] * np.cos(h)
        return i, i * PATH_DS + along, n

    def driveway_quad(self, k: int, n_from: float, n_to: float) -> np.ndarray:
        """Corners (4, 2) of driveway k between lateral offsets n_from and n_to."""
        i0, i1, _ = self.driveways[k]
        return np.array([self.point(i0 * PATH_DS, n_from), self.point(i1 * PATH_DS, n_from),
                         self.point(i1 * PATH_DS, n_to), self.point(i0 * PATH_DS, n_to)])

    def nearest_index(self, xy, hint: int) -> int:
        """Nearest centreline sample, walking from `hint` (cheap for a robot that moved a little)."""
        x, y = xy
        pts, last = self.xy, len(self.xy) - 1

        def d2(i):
            return (pts[i, 0] - x) ** 2 + (pts[i, 1] - y) ** 2

        i, best = hint, d2(hint)
        for step in (1, -1):
            while 0 <= i + step <= last and d2(i + step) < best:
                i += step
                best = d2(i)
        return i

    def curvature(self) -> np.ndarray:
        return np.gradient(np.unwrap(self.heading)) / PATH_DS


# Colour ramps of the scene materials; a scene draws a position u in [0, 1) on each ramp. Test
# scenes draw u from the held-out bands, training scenes from the rest: never-before-seen colours
# and combinations, from the same neighbourhood rather than another city.
RAMPS = {
    "sidewalk": [[135, 135, 130], [165, 165, 158], [195, 190, 180], [178, 150, 140], [160, 150, 120]],
    "grass": [[50, 110, 45], [70, 135, 60], [95, 150, 70], [120, 140, 60]],
    "asphalt": [[45, 45, 48], [62, 62, 64], [80, 80, 84], [70, 74, 92]],
    "sky": [[90, 140, 210], [110, 160, 225], [150, 150, 170], [180, 190, 205]],
}
HELD_OUT_BANDS = ((0.2, 0.3), (0.6, 0.7))


def _ramp(rng: np.random.Generator, name: str, held_out: bool, jitter: float) -> np.ndarray:
    while True:
        u = rng.uniform(0, 1)
        if any(a <= u < b for a, b in HELD_OUT_BANDS) == held_out:
            break
    stops = np.asarray(RAMPS[name], float)
    x = u * (len(stops) - 1)
    k = min(int(x), len(stops) - 2)
    colour = stops[k] + (x - k) * (stops[k + 1] - stops[k])
    return np.clip(colour + rng.uniform(-jitter, jitter, 3), 0, 255)


def _style(rng: np.random.Generator, held_out: bool) -> Style:
    """Scene colours, lighting and densities. Test scenes take their colours from held-out bands."""

    def rgb(base, jitter):
        return np.clip(np.asarray(base, float) + rng.uniform(-jitter, jitter, 3), 0, 255)

    sidewalk = _ramp(rng, "sidewalk", held_out, 8)
    grass = _ramp(rng, "grass", held_out, 8)
    asphalt = _ramp(rng, "asphalt", held_out, 4)
    sky_top = _ramp(rng, "sky", held_out, 10)
    # Driveways look like the sidewalk: the same concrete, a little lighter or darker, no joints
    # across them, a seam along the sidewalk's edges and a few oil stains (render.py).
    driveway = np.clip(sidewalk + rng.uniform(-8, 8, 3) + rng.choice([-1, 1]) * rng.uniform(8, 20), 0, 255)
    return Style(
        sidewalk=sidewalk,
        driveway=driveway,
        grass=grass,
        asphalt=asphalt,
        curb=rgb([190, 190, 185], 15),
        strip=grass * rng.uniform(0.8, 1.05) if rng.random() < 0.7 else rgb([110, 85, 60], 15),
        sky_top=sky_top,
        sky_horizon=rgb([215, 220, 225], 15),
        joint_spacing=rng.uniform(1.2, 2.0),
        texture_seed=int(rng.integers(2**31)),
        brightness=rng.uniform(0.7, 1.15),
        shadow_density=rng.uniform(0.0, 1.5),
        sun_azimuth=rng.uniform(-np.pi, np.pi),
        glare=float(rng.random() < 0.35) * rng.uniform(0.4, 1.0),
        obstacle_every=(8.0, 24.0),
        driveway_every=(8.5, 14.0),
        hedge_fraction=rng.uniform(0.1, 0.4),
    )


def _centreline(rng: np.random.Generator, length: float) -> tuple[np.ndarray, np.ndarray]:
    """Straight runs, gentle curves either way and sharp left turns up to 90 deg.

    The overall heading stays within +-90 deg of the start so the sidewalk never loops onto itself.
    """
    xy, headings = [np.zeros((1, 2))], [np.zeros(1)]
    pos, h, s = np.zeros(2), 0.0, 0.0
    while s < length:
        kind = rng.choice(["straight", "curve", "sharp"], p=[0.5, 0.3, 0.2])
        if kind == "straight":
            run, turn, radius = rng.uniform(8, 45), 0.0, np.inf
        elif kind == "curve":
            turn = rng.uniform(np.radians(10), np.radians(45)) * rng.choice([-1, 1])
            radius = rng.uniform(10, 35)
            run = abs(turn) * radius
        else:
            turn, radius = rng.uniform(np.radians(45), np.radians(90)), rng.uniform(1.8, 3.0)
            run = turn * radius
        if abs(h + turn) > np.pi / 2 + 1e-6:
            turn = -turn  # turn the other way (as a curve) to keep the heading in range
            radius = max(radius, 10.0)
            run = abs(turn) * radius
        steps = max(1, int(round(run / PATH_DS)))
        dh = turn / steps
        # A segment at once; cumsum adds in sequence, so these are the numbers of a step-by-step loop.
        before = np.cumsum(np.concatenate([[h], np.full(steps - 1, dh)]))  # heading at each step's start
        h_mid = before + dh / 2
        moves = PATH_DS * np.stack([np.cos(h_mid), np.sin(h_mid)], 1)
        seg = np.cumsum(np.concatenate([pos[None], moves]), axis=0)[1:]
        xy.append(seg)
        headings.append(before + dh)
        pos, h = seg[-1], float(before[-1] + dh)
        s += steps * PATH_DS
    return np.concatenate(xy), np.concatenate(headings)


def _paint(rng, base, jitter=18):
    return tuple(int(v) for v in np.clip(np.asarray(base, float) + rng.uniform(-jitter, jitter, 3), 0, 255))


def _clear_of_path(scene: Scene, obstacle: Obstacle, clearance: float, exclude: slice | None = None) -> bool:
    """True if the footprint stays `clearance` metres beyond the sidewalk edge everywhere."""
    rel = scene.xy - np.asarray(obstacle.center)
    d2 = rel[:, 0] * rel[:, 0] + rel[:, 1] * rel[:, 1]  # the squared norm, as np.linalg.norm sums it
    if exclude is not None:
        d2[exclude] = np.inf
    return bool(np.sqrt(d2.min()) - obstacle.radius_bound() >= scene.width / 2 + clearance)  # sqrt is monotonic


def _straight_enough(curv: np.ndarray, i: int, half: int, limit: float = 0.04) -> bool:
    lo, hi = max(0, i - half), min(len(curv), i + half + 1)
    return bool(np.all(np.abs(curv[lo:hi]) < limit))


def _lawn_side(scene: Scene, rng: np.random.Generator, curv: np.ndarray) -> list[tuple[int, int]]:
    """Lots with a house, a driveway and sometimes a car; hedges and trees. Returns driveway spans."""
    st, w = scene.style, scene.width
    edge = w / 2
    spans = []
    s = rng.uniform(2, 10)
    while s < scene.length - 10:
        lot = rng.uniform(*st.driveway_every)
        i_lot = int((s + lot / 2) / PATH_DS)
        setback = rng.uniform(5, 11)
        house_w = min(lot - 3, rng.uniform(7, 13))
        straight = _straight_enough(curv, i_lot, int(lot / 2 / PATH_DS), limit=0.12)
        house = Obstacle(
            kind="house",
            center=tuple(scene.xy[i_lot] + (edge + setback + 4.5) * scene.normal(i_lot)),
            size=(house_w, 9.0),
            angle=float(scene.heading[i_lot]),
            bottom=0.0,
            top=rng.uniform(3.5, 7.0),
            color=_paint(rng, rng.choice([[200, 190, 170], [170, 120, 100], [150, 160, 170], [220, 215, 205]]), 25),
            color_top=_paint(rng, [90, 70, 70], 25),
            split=2.8,
            solid=True,
        )
        if _clear_of_path(scene, house, 4.0):
            scene.obstacles.append(house)
            if straight and rng.random() < 0.95:
                dw = rng.uniform(3.2, 6.0)
                i0 = int((s + rng.uniform(0.5, lot - dw - 0.5)) / PATH_DS)
                i1 = i0 + int(dw / PATH_DS)
                scene.driveways.append((i0, i1, edge + setback))
                spans.append((i0, i1))
                if rng.random() < 0.3:  # a car parked in the driveway, nose over the sidewalk
                    depth = rng.uniform(0.25, w - MIN_GAP)
                    c = min((i0 + i1) // 2, len(scene.xy) - 1)  # the last lot may run past the end
                    centre = scene.xy[c] + (edge - depth + 2.2) * scene.normal(c)
                    car = Obstacle(kind="car", center=tuple(centre), size=(4.4, 1.8),
                                   angle=float(scene.heading[c] + np.pi / 2), bottom=0.0, top=1.5,
                                   color=_paint(rng, [30, 30, 30], 10), color_top=_paint(rng, rng.choice(
                                       [[180, 30, 30], [30, 60, 160], [200, 200, 205], [40, 40, 45]]), 30),
                                   split=0.45, solid=True)
                    scene.obstacles.append(car)
        s += lot
    # Hedges line parts of the lawn edge, never across a driveway.
    blocked = np.zeros(len(scene.xy), bool)
    for i0, i1 in spans:
        blocked[max(0, i0 - 4): i1 + 5] = True
    i = 0
    while i < len(scene.xy) - 1:
        run = int(rng.uniform(4, 20) / PATH_DS)
        if rng.random() < st.hedge_fraction:
            colour, height = _paint(rng, [35, 85, 35], 15), rng.uniform(0.8, 1.6)
            offset = edge + rng.uniform(0.05, 0.3) + 0.35
            for j in range(i, min(i + run, len(scene.xy) - 1), 4):
                if blocked[j] or abs(curv[j]) > 0.2:
                    continue
                hedge = Obstacle(kind="hedge", center=tuple(scene.xy[j] + offset * scene.normal(j)), size=(0.35, 0.0),
                                 angle=0.0, bottom=0.0, top=height, color=colour, color_top=colour, split=height,
                                 solid=True)
                if _clear_of_path(scene, hedge, 0.04):
                    scene.obstacles.append(hedge)
        i += run
    # Trees on the lawn, their canopy high above the robot.
    for _ in range(int(scene.length / 12)):
        j = int(rng.integers(len(scene.xy)))
        n = edge + rng.uniform(1.5, 5.0)
        trunk = Obstacle(kind="trunk", center=tuple(scene.xy[j] + n * scene.normal(j)),
                         size=(rng.uniform(0.12, 0.25), 0.0), angle=0.0, bottom=0.0, top=2.5,
                         color=_paint(rng, [90, 65, 45], 15), color_top=_paint(rng, [90, 65, 45], 15), split=2.5,
                         solid=True)
        if _clear_of_path(scene, trunk, 1.0) and not blocked[j]:
            scene.obstacles.append(trunk)
            canopy = Obstacle(kind="canopy", center=trunk.center, size=(rng.uniform(1.5, 3.0), 0.0), angle=0.0,
                              bottom=2.2, top=5.5, color=_paint(rng, [45, 100, 40], 20),
                              color_top=_paint(rng, [45, 100, 40], 20), split=5.5, solid=False)
            scene.obstacles.append(canopy)
    return spans


def _sidewalk_obstacles(scene: Scene, rng: np.random.Generator, spans, curv) -> None:
    """Bicycles, bins, bushes, overhanging foliage and poles, each leaving a gap of at least MIN_GAP."""
    st, w = scene.style, scene.width
    edge = w / 2
    at_driveway = np.zeros(len(scene.xy), bool)
    for i0, i1 in spans:
        at_driveway[max(0, i0 - 2): i1 + 3] = True
    s = rng.uniform(6, 12)
    kinds = ["bicycle", "bin", "bush", "foliage", "pole"]
    weights = [0.22, 0.22, 0.22, 0.2, 0.14]
    while s < scene.length - 5:
        i = int(s / PATH_DS)
        s += rng.uniform(*st.obstacle_every)
        if abs(curv[i]) > 0.15 or at_driveway[i]:
            continue
        kind = rng.choice(kinds, p=weights)
        side = rng.choice([-1, 1])  # -1: street side, +1: lawn side
        max_depth = w - MIN_GAP  # how far into the sidewalk it may reach from its edge
        if kind == "bicycle":
            depth = rng.uniform(0.35, min(0.6, max_depth))
            n = side * (edge - depth + 0.25)
            ob = Obstacle(kind="bicycle", center=tuple(scene.xy[i] + n * scene.normal(i)), size=(1.7, 0.5),
                          angle=float(scene.heading[i] + rng.uniform(-0.15, 0.15)), bottom=0.0, top=1.0,
                          color=_paint(rng, [40, 40, 45], 15),
                          color_top=_paint(rng, rng.choice([[200, 40, 40], [40, 90, 200], [230, 200, 40]]), 30),
                          split=0.6, solid=True)
        elif kind == "bin":
            size = rng.uniform(0.5, 0.75)
            depth = rng.uniform(size * 0.6, min(size + 0.1, max_depth))
            n = side * (edge - depth + size / 2)
            ob = Obstacle(kind="bin", center=tuple(scene.xy[i] + n * scene.normal(i)), size=(size, size),
                          angle=float(scene.heading[i] + rng.uniform(-0.4, 0.4)), bottom=0.0,
                          top=rng.uniform(0.9, 1.15),
                          color=_paint(rng, rng.choice([[30, 80, 40], [40, 40, 45], [30, 60, 150], [120, 120, 125]]),
                                       20),
                          color_top=_paint(rng, [35, 35, 40], 15), split=0.85, solid=True)
        elif kind == "bush":
            r = rng.uniform(0.4, 0.9)
            depth = rng.uniform(0.3, min(r + 0.3, max_depth))
            n = side * (edge - depth + r)
            ob = Obstacle(kind="bush", center=tuple(scene.xy[i] + n * scene.normal(i)), size=(r, 0.0), angle=0.0,
                          bottom=0.0, top=rng.uniform(0.6, 1.3), color=_paint(rng, [40, 95, 35], 20),
                          color_top=_paint(rng, [50, 110, 40], 20), split=1.3, solid=True)
        elif kind == "foliage":  # branches hanging low over the sidewalk from the lawn side
            r = rng.uniform(0.6, 1.2)
            depth = rng.uniform(0.4, min(r + 0.3, max_depth))
            n = edge - depth + r
            low = rng.random() < 0.8
            ob = Obstacle(kind="foliage", center=tuple(scene.xy[i] + n * scene.normal(i)), size=(r, 0.0), angle=0.0,
                          bottom=rng.uniform(0.1, 0.3) if low else rng.uniform(0.7, 1.0), top=rng.uniform(1.6, 2.4),
                          color=_paint(rng, [55, 115, 45], 25), color_top=_paint(rng, [55, 115, 45], 25), split=3.0,
                          solid=low)
        else:  # anywhere from the edge inwards, as long as the gap beside it stays
            r = rng.uniform(0.06, 0.15)
            n = side * (edge - rng.uniform(0.15, max(0.16, w - MIN_GAP - r)))
            ob = Obstacle(kind="pole", center=tuple(scene.xy[i] + n * scene.normal(i)), size=(r, 0.0), angle=0.0,
                          bottom=0.0, top=3.5, color=_paint(rng, [110, 110, 115], 25),
                          color_top=_paint(rng, [110, 110, 115], 25), split=3.5, solid=True)
        scene.obstacles.append(ob)


def _blob(rng: np.random.Generator, centre, rx: float, ry: float) -> np.ndarray:
    t = np.linspace(0, 2 * np.pi, 16, endpoint=False)
    wobble = 1 + 0.25 * rng.standard_normal(16)
    a = rng.uniform(0, np.pi)
    pts = np.stack([rx * wobble * np.cos(t), ry * wobble * np.sin(t)], 1)
    return np.asarray(centre) + pts @ np.array([[np.cos(a), np.sin(a)], [-np.sin(a), np.cos(a)]])


def _shadows(scene: Scene, rng: np.random.Generator) -> None:
    """Soft blobs of shade from trees and houses across the sidewalk, and oil stains on driveways."""
    for i0, i1, far in scene.driveways:
        for _ in range(rng.integers(0, 3)):
            i = min(int(rng.integers(i0, i1 + 1)), len(scene.xy) - 1)  # a driveway may run past the end
            n = rng.uniform(scene.width / 2 + 0.8, far - 0.5)
            scene.shadows.append(_blob(rng, scene.xy[i] + n * scene.normal(i), *rng.uniform(0.2, 0.6, 2)))
    for _ in range(int(scene.length / 10 * scene.style.shadow_density)):
        i = int(rng.integers(len(scene.xy)))
        centre = scene.xy[i] + rng.uniform(-3, 3) * scene.normal(i)
        scene.shadows.append(_blob(rng, centre, rng.uniform(0.8, 3.0), rng.uniform(0.6, 2.0)))


def generate(seed: int, length: float = SCENE_LENGTH) -> Scene:
    """The scene of `seed`: deterministic, `length` metres of sidewalk."""
    rng = np.random.default_rng(seed)
    held_out = seed >= TEST_SEED_BASE
    style = _style(rng, held_out)
    xy, heading = _centreline(rng, length)
    scene = Scene(
        seed=seed,
        style=style,
        width=float(rng.uniform(1.5, 2.5)),
        strip=float(rng.uniform(0.5, 2.0)) if rng.random() < 0.5 else 0.0,
        curb=0.15,
        street=float(rng.uniform(6.0, 9.0)),
        xy=xy,
        heading=heading,
    )
    curv = scene.curvature()
    spans = _lawn_side(scene, rng, curv)
    _sidewalk_obstacles(scene, rng, spans, curv)
    _shadows(scene, rng)
    return scene


def straight(length: float = 40.0, width: float = 2.0, obstacles=(), driveways=(), strip: float = 0.0,
             seed: int = 0) -> Scene:
    """A hand-built straight sidewalk along +x: for tests and experiments.

    obstacles: Obstacle instances; driveways: (s_from, s_to) spans on the lawn side.
    """
    rng = np.random.default_rng(seed)
    n = int(length / PATH_DS) + 1
    xy = np.stack([np.arange(n) * PATH_DS, np.zeros(n)], 1)
    scene = Scene(seed=seed, style=_style(rng, False), width=width, strip=strip, curb=0.15, street=7.0,
                  xy=xy, heading=np.zeros(n), obstacles=list(obstacles))
    scene.style.glare = 0.0
    scene.style.shadow_density = 0.0
    scene.driveways = [(int(a / PATH_DS), int(b / PATH_DS), width / 2 + 6.0) for a, b in driveways]
    return scene


def box(kind: str, s: float, n: float, length: float, width: float, height: float = 1.0,
        color=(200, 30, 30)) -> Obstacle:
    """A solid box obstacle on a `straight` scene, centred at arc length s, lateral offset n."""
    return Obstacle(kind=kind, center=(s, n), size=(length, width), angle=0.0, bottom=0.0, top=height, color=color,
                    color_top=color, split=height, solid=True)
