"""Procedural orthophoto content: the structure correlation needs and fails on.

A scene is painted on the ortho grid (north-up, ``gsd_m`` metres per pixel)
from a few layers, each a cheap vectorised raster or a handful of OpenCV
polygon fills:

* fields (Voronoi parcels) with crop rows at random orientations and periods,
  and darker boundaries (hedgerows / tracks);
* terrain shading from the DEM (the ortho's sun, recorded in ``world.json``);
* water (the lowest basin of the terrain, flattened in the DEM): dark, nearly
  textureless -- correlation fails there;
* roads with dashed centre lines and intersections (straight through-roads and a
  town street grid);
* buildings with gable roofs and cast shadows, burnt into the DEM as blocks;
* trees (scattered, and an orchard: a regular grid);
* repeated structure: a subdivision of identical houses and a car park with
  regular stripes -- the ambiguous patterns that make correlation pick a
  wrong, equally good peak.

Layers are drawn in *scene metres*: x east from the raster's left edge, y south
from its top edge; ``scene_px = scene_m / gsd_m``.

References
----------
Fischler & Bolles (1981), Sec. IV.E: landmarks are found by cross correlation,
which makes gross errors on repeated or textureless structure.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.spatial import Voronoi

from data_synth.terrain import hillshade

__all__ = ["Building", "SceneOptions", "Scene", "make_scene", "paint_ortho", "burn_buildings",
           "draw_building", "building_polygon"]

_SHIFT = 4  # sub-pixel bits for OpenCV drawing
_SCALE = 1 << _SHIFT


@dataclass(frozen=True)
class Building:
    """A rectangular building: centre (scene m), size (m), angle (rad), height (m)."""

    cx: float
    cy: float
    width: float
    length: float
    angle: float
    height: float
    roof_rgb: tuple[int, int, int]


@dataclass(frozen=True)
class SceneOptions:
    """How much of each content layer to place (densities per km^2)."""

    field_size_m: float = 160.0
    roads_per_km: float = 0.8
    town_fraction: float = 0.18
    trees_per_km2: float = 400.0
    water_fraction: float = 0.03
    subdivision: bool = True
    orchard: bool = True
    car_park: bool = True


@dataclass
class Scene:
    """The vector content of a world, in scene metres."""

    width_m: float
    height_m: float
    fields: list[np.ndarray] = field(default_factory=list)
    roads: list[tuple[np.ndarray, float]] = field(default_factory=list)
    buildings: list[Building] = field(default_factory=list)
    trees: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    car_parks: list[tuple[float, float, float, float, float]] = field(default_factory=list)


def building_polygon(b: Building) -> np.ndarray:
    """(4, 2) footprint corners, scene metres."""
    c, s = np.cos(b.angle), np.sin(b.angle)
    hw, hl = b.width / 2, b.length / 2
    local = np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]])
    return local @ np.array([[c, s], [-s, c]]) + [b.cx, b.cy]


def _px(poly_m: np.ndarray, gsd: float) -> np.ndarray:
    """Fixed-point OpenCV coordinates; OpenCV puts pixel centres at integers."""
    return np.round((np.asarray(poly_m) / gsd - 0.5) * _SCALE).astype(np.int32)


def _random_rgb(rng, base, spread) -> tuple[int, int, int]:
    c = np.clip(np.asarray(base) + rng.normal(0, spread, 3), 0, 255)
    return tuple(int(v) for v in c)


def make_scene(width_m: float, height_m: float, rng, options: SceneOptions | None = None) -> Scene:
    """Random vector content for a ``width_m`` x ``height_m`` world."""
    opt = options or SceneOptions()
    rng = np.random.default_rng(rng)
    scene = Scene(width_m, height_m)
    area_km2 = width_m * height_m / 1e6

    # fields: Voronoi parcels, clipped by drawing order to the raster
    n_fields = max(4, int(width_m * height_m / opt.field_size_m**2))
    seeds = rng.uniform([0, 0], [width_m, height_m], (n_fields, 2))
    far = 10 * max(width_m, height_m)
    vor = Voronoi(np.vstack([seeds, [[-far, -far], [far, -far], [far, far], [-far, far]]]))
    for i in range(n_fields):
        region = vor.regions[vor.point_region[i]]
        if -1 in region or not region:
            continue
        scene.fields.append(vor.vertices[region])

    # through-roads: straight lines across the world
    n_roads = max(1, int(round(opt.roads_per_km * (width_m + height_m) / 2000)))
    for _ in range(n_roads):
        p = rng.uniform([0.2 * width_m, 0.2 * height_m], [0.8 * width_m, 0.8 * height_m])
        a = rng.uniform(0, np.pi)
        d = np.array([np.cos(a), np.sin(a)]) * 2 * (width_m + height_m)
        scene.roads.append((np.array([p - d, p + d]), float(rng.uniform(8, 12))))

    # a town: street grid with houses along the streets
    if opt.town_fraction > 0:
        _add_town(scene, rng, opt)

    # scattered trees
    n_trees = int(opt.trees_per_km2 * area_km2)
    trees = np.column_stack([rng.uniform(0, width_m, n_trees), rng.uniform(0, height_m, n_trees),
                             rng.uniform(2.0, 5.0, n_trees)])
    if opt.orchard:
        cx, cy = rng.uniform([0.1 * width_m, 0.1 * height_m], [0.9 * width_m, 0.9 * height_m])
        gx, gy = np.meshgrid(np.arange(-6, 7) * 7.0, np.arange(-4, 5) * 7.0)
        trees = np.vstack([trees, np.column_stack([gx.ravel() + cx, gy.ravel() + cy,
                                                   np.full(gx.size, 2.5)])])
    scene.trees = trees
    return scene


def _add_town(scene: Scene, rng, opt: SceneOptions) -> None:
    w, h = scene.width_m, scene.height_m
    side = np.sqrt(opt.town_fraction * w * h)
    side_x, side_y = min(side * 1.3, 0.9 * w), min(side / 1.3, 0.9 * h)
    cx, cy = rng.uniform([side_x / 2, side_y / 2], [w - side_x / 2, h - side_y / 2])
    a = rng.uniform(-0.6, 0.6)
    u, v = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
    block = rng.uniform(90.0, 120.0)
    nx, ny = int(side_x // block), int(side_y // block)
    if nx == 0 or ny == 0:  # too small a world for a street grid
        return
    origin = np.array([cx, cy]) - u * nx * block / 2 - v * ny * block / 2
    for i in range(nx + 1):  # streets along v
        p0 = origin + u * i * block
        scene.roads.append((np.array([p0, p0 + v * ny * block]), 7.0))
    for j in range(ny + 1):  # streets along u
        p0 = origin + v * j * block
        scene.roads.append((np.array([p0, p0 + u * nx * block]), 7.0))
    subdivision = (int(rng.integers(nx)), int(rng.integers(ny))) if opt.subdivision else None
    car_park = (int(rng.integers(nx)), int(rng.integers(ny))) if opt.car_park else None
    if car_park == subdivision and nx * ny > 1:
        car_park = ((car_park[0] + 1) % nx, car_park[1])
    same_roof = _random_rgb(rng, (150, 70, 55), 10)
    for i in range(nx):
        for j in range(ny):
            corner = origin + u * i * block + v * j * block
            if (i, j) == car_park:
                c = corner + (u + v) * block / 2
                scene.car_parks.append((c[0], c[1], block - 20, block - 20, a))
                continue
            identical = (i, j) == subdivision
            for row in (0.27, 0.73):
                t = 12.0
                while t < block - 12.0:
                    if identical:
                        bw, bl, hgt, roof, gap = 10.0, 14.0, 6.0, same_roof, 6.0
                    else:
                        bw, bl = rng.uniform(8, 16), rng.uniform(10, 24)
                        hgt = rng.choice([4.0, 6.0, 9.0, 15.0, 25.0], p=[.25, .4, .2, .1, .05])
                        roof = _random_rgb(rng, [(150, 70, 55), (110, 110, 115), (160, 150, 130)]
                                           [int(rng.integers(3))], 18)
                        gap = rng.uniform(4, 12)
                    if t + bl > block - 10.0:
                        break
                    c = corner + u * (t + bl / 2) + v * row * block
                    scene.buildings.append(Building(c[0], c[1], bw, bl, a, float(hgt), roof))
                    t += bl + gap


def _noise(shape, rng, scale_px: float) -> np.ndarray:
    """(H, W) float32 smooth noise, unit-ish std, correlation length ``scale_px``."""
    h, w = shape
    f = max(1.0, scale_px / 2)
    sh, sw = max(2, int(np.ceil(h / f)) + 2), max(2, int(np.ceil(w / f)) + 2)
    small = rng.standard_normal((sh, sw)).astype(np.float32)
    small = cv2.GaussianBlur(small, (0, 0), 1.0)
    small /= small.std() + 1e-9
    return cv2.resize(small, (int(sw * f), int(sh * f)), interpolation=cv2.INTER_CUBIC)[:h, :w]


def paint_ortho(scene: Scene, dem: np.ndarray, dem_cell_m: float, gsd_m: float,
                shape: tuple[int, int], rng, *, sun_azimuth_deg: float = 160.0,
                sun_elevation_deg: float = 50.0, water_mask: np.ndarray | None = None
                ) -> np.ndarray:
    """(H, W, 3) uint8 RGB ortho of ``scene`` over ``dem`` (its own grid)."""
    rng = np.random.default_rng(rng)
    H, W = shape
    labels = np.zeros(shape, np.uint16)
    n = len(scene.fields)
    for k, poly in enumerate(scene.fields):
        cv2.fillPoly(labels, [_px(poly, gsd_m)], int(k + 1), lineType=cv2.LINE_8, shift=_SHIFT)
    # per-field look: palette colour, crop-row orientation/period/contrast
    palette = np.array([[88, 120, 52], [120, 140, 60], [150, 135, 90], [125, 100, 70],
                        [100, 128, 70], [170, 160, 110]], np.float32)
    base = palette[rng.integers(len(palette), size=n + 1)] + rng.normal(0, 8, (n + 1, 3))
    theta = rng.uniform(0, np.pi, n + 1).astype(np.float32)
    period = (rng.uniform(1.5, 6.0, n + 1) / gsd_m).astype(np.float32)
    contrast = np.where(rng.random(n + 1) < 0.6, rng.uniform(0.06, 0.2, n + 1), 0.0).astype(np.float32)
    noise = 0.06 * _noise(shape, rng, 4.0 / gsd_m) + 0.05 * _noise(shape, rng, 40.0 / gsd_m)
    grain = rng.standard_normal(shape).astype(np.float32)
    cols = np.arange(W, dtype=np.float32)[None, :]
    img = np.empty((H, W, 3), np.float32)
    for r0 in range(0, H, 256):  # strips keep the temporaries in cache
        r1 = min(r0 + 256, H)
        lab = labels[r0:r1]
        rows = np.arange(r0, r1, dtype=np.float32)[:, None]
        th = theta[lab]
        phase = (cols * np.cos(th) + rows * np.sin(th)) * (2 * np.pi / period[lab])
        gain = 1.0 + contrast[lab] * np.sin(phase)
        gain += noise[r0:r1]
        gain += 0.04 * grain[r0:r1]
        img[r0:r1] = base[lab] * gain[..., None]
    del noise, grain
    # field boundaries: darker hedgerows / tracks
    edges = cv2.morphologyEx(labels, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0
    edges = cv2.dilate(edges.astype(np.uint8), np.ones((max(1, int(1.5 / gsd_m)),) * 2, np.uint8))
    img[edges > 0] *= 0.7

    # terrain shading (the ortho's sun)
    shade = hillshade(dem, dem_cell_m, sun_azimuth_deg, sun_elevation_deg)
    flat = np.sin(np.radians(sun_elevation_deg))
    shade_o = cv2.resize(shade / flat, (W, H), interpolation=cv2.INTER_LINEAR)
    img *= np.clip(shade_o, 0.3, 1.6)[..., None]

    if water_mask is not None and water_mask.any():
        wm = cv2.resize(water_mask.astype(np.float32), (W, H), interpolation=cv2.INTER_LINEAR)
        wm = cv2.GaussianBlur(wm, (0, 0), 1.0 / gsd_m)
        ripple = 1 + 0.03 * _noise(shape, rng, 8 / gsd_m)
        a = np.clip((wm - 0.4) * 5, 0, 1)
        wet = np.nonzero(a > 0)  # blend only where there is water
        water = np.array([38, 58, 66], np.float32) * ripple[wet][:, None]
        aw = a[wet][:, None]
        img[wet] = img[wet] * (1 - aw) + water * aw

    _draw_roads(img, scene, gsd_m, rng)
    for lot in scene.car_parks:
        _draw_car_park(img, lot, gsd_m, rng)
    sun = _shadow_vector(sun_azimuth_deg, sun_elevation_deg)
    _draw_trees(img, scene.trees, gsd_m, sun, rng)
    for b in scene.buildings:
        draw_building(img, b, gsd_m, sun)
    return np.clip(img, 0, 255).astype(np.uint8)


def _shadow_vector(azimuth_deg: float, elevation_deg: float) -> np.ndarray:
    """Scene-metre shadow displacement per metre of height (away from the sun)."""
    az = np.radians(azimuth_deg)
    east, north = -np.sin(az), -np.cos(az)
    return np.array([east, -north]) / np.tan(np.radians(elevation_deg))


def _draw_roads(img, scene, gsd, rng) -> None:
    asphalt = (82.0, 84.0, 88.0)
    for line, width in scene.roads:
        p = _px(line, gsd)
        cv2.line(img, tuple(p[0]), tuple(p[1]), (150, 140, 120), int(round((width + 2) / gsd)),
                 cv2.LINE_AA, _SHIFT)
    for line, width in scene.roads:
        p = _px(line, gsd)
        cv2.line(img, tuple(p[0]), tuple(p[1]), asphalt, int(round(width / gsd)), cv2.LINE_AA, _SHIFT)
    for line, width in scene.roads:
        if width < 8:
            continue
        a, b = line
        length = np.linalg.norm(b - a)
        d = (b - a) / length
        starts = np.arange(0.0, length, 12.0)
        segs = np.stack([a + d * starts[:, None], a + d * (starts[:, None] + 3.0)], axis=1)
        segs = _px(segs, gsd)
        thick = max(1, int(round(0.3 / gsd)))
        cv2.polylines(img, list(segs), False, (225, 225, 215), thick, cv2.LINE_AA, _SHIFT)


def _draw_car_park(img, lot, gsd, rng) -> None:
    cx, cy, w, h, a = lot
    rect = building_polygon(Building(cx, cy, h, w, a, 0.0, (0, 0, 0)))
    cv2.fillPoly(img, [_px(rect, gsd)], (95, 95, 98), cv2.LINE_AA, _SHIFT)
    u, v = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
    thick = max(1, int(round(0.15 / gsd * 2)))
    for row in np.arange(-h / 2 + 6, h / 2 - 5, 16.0):
        for t in np.arange(-w / 2 + 2, w / 2 - 1, 2.6):
            p0 = np.array([cx, cy]) + u * t + v * row
            seg = _px(np.array([p0, p0 + v * 5.0]), gsd)
            cv2.line(img, tuple(seg[0]), tuple(seg[1]), (230, 230, 225), thick, cv2.LINE_AA, _SHIFT)


def _draw_trees(img, trees, gsd, sun, rng) -> None:
    if len(trees) == 0:
        return
    shadow = np.zeros(img.shape[:2], np.float32)
    crowns = np.zeros(img.shape[:2], np.float32)
    for x, y, r in trees:
        off = sun * r * 1.5
        c = _px([x + off[0], y + off[1]], gsd)
        cv2.circle(shadow, tuple(c), int(r / gsd * _SCALE), 1.0, -1, cv2.LINE_AA, _SHIFT)
        cv2.circle(crowns, tuple(_px([x, y], gsd)), int(r / gsd * _SCALE), 1.0, -1, cv2.LINE_AA, _SHIFT)
    shaded = np.nonzero(shadow > 0)
    img[shaded] *= (1 - 0.5 * np.clip(shadow[shaded], 0, 1))[:, None]
    crown = np.array([38, 70, 32], np.float32)
    grain = rng.standard_normal(img.shape[:2]).astype(np.float32)
    inside = np.nonzero(crowns > 0)
    a = np.clip(crowns[inside], 0, 1)[:, None]
    mottled = crown * (1 + 0.25 * grain[inside])[:, None]
    img[inside] = img[inside] * (1 - a) + mottled * a


def draw_building(img: np.ndarray, b: Building, gsd: float, shadow_per_m: np.ndarray) -> None:
    """Paint a building's cast shadow and gable roof into ``img`` (float RGB, in place)."""
    foot = building_polygon(b)
    cast = foot + shadow_per_m * b.height
    hull = cv2.convexHull(_px(np.vstack([foot, cast]), gsd))[:, 0, :]
    win = _window(hull, img.shape)
    if win is None:
        return
    x0, y0, x1, y1 = win
    mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.fillPoly(mask, [(hull - [x0 * _SCALE, y0 * _SCALE]).astype(np.int32)], 255, cv2.LINE_AA, _SHIFT)
    sub = img[y0:y1, x0:x1]
    sub *= (1 - 0.55 * mask[..., None] / 255.0)
    roof = np.asarray(b.roof_rgb, float)
    # gable: the two halves either side of the ridge (along the length) differ in light
    c, s = np.cos(b.angle), np.sin(b.angle)
    ridge_n = np.array([-s, c])
    half = np.array([foot[0], foot[1], (foot[1] + foot[2]) / 2, (foot[0] + foot[3]) / 2])
    cv2.fillPoly(img, [_px(foot, gsd)], tuple(roof * 0.82), cv2.LINE_AA, _SHIFT)
    lit = 1.08 if ridge_n @ -shadow_per_m > 0 else 0.9
    cv2.fillPoly(img, [_px(half, gsd)], tuple(np.clip(roof * lit, 0, 255)), cv2.LINE_AA, _SHIFT)


def burn_buildings(dem: np.ndarray, buildings, dem_cell_m: float) -> np.ndarray:
    """Copy of ``dem`` with each footprint raised to its ground height + building height."""
    out = dem.copy()
    for b in buildings:
        p = _px(building_polygon(b), dem_cell_m)
        win = _window(p, dem.shape)
        if win is None:
            continue
        x0, y0, x1, y1 = win
        mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
        cv2.fillPoly(mask, [(p - [x0 * _SCALE, y0 * _SCALE]).astype(np.int32)], 1, cv2.LINE_8, _SHIFT)
        inside = mask > 0
        if not inside.any():
            continue
        sub = out[y0:y1, x0:x1]
        ground = float(dem[y0:y1, x0:x1][inside].min())
        sub[inside] = np.maximum(sub[inside], ground + b.height)
    return out


def _window(poly_fixed: np.ndarray, shape) -> tuple[int, int, int, int] | None:
    """Integer pixel window (x0, y0, x1, y1) holding a fixed-point polygon, clipped."""
    x0 = max(int(poly_fixed[:, 0].min()) // _SCALE - 1, 0)
    y0 = max(int(poly_fixed[:, 1].min()) // _SCALE - 1, 0)
    x1 = min(int(poly_fixed[:, 0].max()) // _SCALE + 2, shape[1])
    y1 = min(int(poly_fixed[:, 1].max()) // _SCALE + 2, shape[0])
    if x0 >= x1 or y0 >= y1:
        return None
    return x0, y0, x1, y1
