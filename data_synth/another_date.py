"""A world seen on two dates: a reference ortho and a frame of "another date".

Every other synthetic frame is rendered from the very ortho its landmark
chips come from; a real frame differs from its reference ortho by date,
season and sensor. :func:`make_two_dates` builds the same terrain and
permanent content (fields' boundaries, roads, buildings) twice:

* **reference** (date A): :func:`~data_synth.make_world`'s ortho plus parked and
  driving vehicles, softened to an *effective* resolution (a Gaussian of
  ``reference_blur_m``, like a national ortho resampled finer than it resolves);
* **other date** (date B), what the frames are rendered from: vehicles moved,
  removed and new; trees lost, grown and new; another sun (cast shadows and
  hill shading move); a fraction of the fields repainted (another crop, another
  season's colour and row pattern); another sensor's response (per-band gain and
  gamma).

``TwoDates.impermanent`` marks the reference pixels whose look changed by
construction (vehicles of both dates, tree crowns and their shadows under both
suns, building shadows under both suns, the interiors of repainted fields): a
landmark whose feature patch is mostly clear of it is *permanent*, the kind a
front end must still match.

References
----------
Fischler & Bolles (1981), Sec. IV.E (landmarks in reference imagery of another
time: the correlator's gross errors).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np

from data_synth._world import World
from data_synth._world_gen import DEFAULT_CENTER, DEFAULT_CRS, _scene_origin, generate_parts
from data_synth.terrain import hillshade
from data_synth.imagery import (_SCALE, _SHIFT, Building, _px, _shadow_vector, building_polygon,
                                burn_buildings, paint_ortho)

__all__ = ["DateChange", "TwoDates", "make_two_dates", "permanent_landmarks"]


@dataclass(frozen=True)
class DateChange:
    """How date B differs from date A.

    Parameters
    ----------
    sun_azimuth_deg, sun_elevation_deg : float
        Date B's sun (date A: ``make_world``'s 160, 50).
    repaint_fraction : float
        Fraction of fields with another crop look (colour, rows, texture).
    season_rgb : (3,) floats
        Colour gain of repainted fields (autumn: redder, less green).
    trees_lost, trees_new : float
        Fraction of trees gone, and new trees (fraction of the old count).
    tree_growth : float
        Crown radius factor of the trees that stay.
    vehicles_per_km2 : float
        Vehicles on each date (on roads and in car parks).
    vehicles_kept : float
        Fraction of date A's vehicles still in place on date B.
    reference_blur_m : float
        Effective resolution of the reference: Gaussian sigma (m) over the
        ortho, which keeps its pixel size.
    sensor_gain : (3,) floats
        Date B's per-band response (R, G, B gains).
    sensor_gamma : float
        Date B's tone curve ``255 (I / 255) ** gamma``.
    """

    sun_azimuth_deg: float = 230.0
    sun_elevation_deg: float = 32.0
    repaint_fraction: float = 0.5
    season_rgb: tuple[float, float, float] = (1.15, 0.85, 0.8)
    trees_lost: float = 0.25
    trees_new: float = 0.25
    tree_growth: float = 1.3
    vehicles_per_km2: float = 400.0
    vehicles_kept: float = 0.3
    reference_blur_m: float = 1.0
    sensor_gain: tuple[float, float, float] = (0.85, 1.0, 1.25)
    sensor_gamma: float = 0.75

    @classmethod
    def none(cls) -> "DateChange":
        """No change at all (date B = date A, sharp reference): the control."""
        return cls(160.0, 50.0, 0.0, (1.0, 1.0, 1.0), 0.0, 0.0, 1.0, 0.0, 1.0, 0.0,
                   (1.0, 1.0, 1.0), 1.0)


@dataclass
class TwoDates:
    """The reference world (date A, softened) and the world of date B.

    Attributes
    ----------
    reference : World
        Landmarks and chips come from its ortho.
    other : World
        Frames are rendered from it (same DEM, same CRS and grid).
    impermanent : (H, W) bool array
        Reference pixels whose look changed by construction.
    change : DateChange
    """

    reference: World
    other: World
    impermanent: np.ndarray
    change: DateChange


def _vehicles(content, n: int, rng) -> np.ndarray:
    """(n, 5) vehicles ``x, y, length, width, angle`` (scene metres) on roads and car parks."""
    out = np.zeros((0, 5))
    if n <= 0:
        return out
    rows = []
    lots = content.car_parks
    n_lot = n // 3 if lots else 0
    for k in range(n_lot):
        cx, cy, w, h, a = lots[k % len(lots)]
        u = rng.uniform(-0.45, 0.45, 2) * [w, h]
        rows.append([cx + u[0] * np.cos(a) - u[1] * np.sin(a),
                     cy + u[0] * np.sin(a) + u[1] * np.cos(a), 4.5, 1.9, a + np.pi / 2])
    roads = content.roads
    if roads:
        pick = rng.integers(len(roads), size=n - n_lot)
        for k in pick:
            (a, b), width = roads[k]
            t = rng.uniform(0, 1)
            d = (b - a) / np.linalg.norm(b - a)
            side = rng.choice([-1, 1]) * width / 4
            p = a + t * (b - a) + side * np.array([-d[1], d[0]])
            rows.append([p[0], p[1], rng.uniform(4, 6), 1.9, np.arctan2(d[1], d[0])])
    v = np.array(rows, float).reshape(-1, 5)
    inside = ((v[:, 0] > 0) & (v[:, 1] > 0) & (v[:, 0] < content.width_m)
              & (v[:, 1] < content.height_m))
    return v[inside] if len(v) else out


def _vehicle_polys(v: np.ndarray, gsd: float) -> list[np.ndarray]:
    return [_px(building_polygon(Building(x, y, w, length, a, 0.0, (0, 0, 0))), gsd)
            for x, y, length, w, a in v]


def _draw_vehicles(img: np.ndarray, v: np.ndarray, gsd: float, rng) -> None:
    palette = np.array([[230, 230, 232], [30, 30, 35], [150, 20, 25], [40, 60, 140],
                        [170, 170, 175], [200, 180, 60]], float)
    colours = palette[rng.integers(len(palette), size=len(v))]
    for poly, c in zip(_vehicle_polys(v, gsd), colours, strict=True):
        cv2.fillPoly(img, [poly], tuple(float(x) for x in c), cv2.LINE_AA, _SHIFT)


def _field_labels(content, gsd: float, shape) -> np.ndarray:
    labels = np.zeros(shape, np.uint16)
    for k, poly in enumerate(content.fields):
        cv2.fillPoly(labels, [_px(poly, gsd)], int(k + 1), lineType=cv2.LINE_8, shift=_SHIFT)
    return labels


def _shadow_mask(content, trees: np.ndarray, gsd: float, shape, suns) -> np.ndarray:
    """Tree crowns with their shadows and building cast shadows, for each sun."""
    mask = np.zeros(shape, np.uint8)
    for az, el in suns:
        sun = _shadow_vector(az, el)
        for x, y, r in trees:
            off = sun * r * 1.5
            for c in ((x, y), (x + off[0], y + off[1])):
                cv2.circle(mask, tuple(_px(list(c), gsd)), int(r / gsd * _SCALE), 1, -1,
                           cv2.LINE_8, _SHIFT)
        for b in content.buildings:
            foot = building_polygon(b)
            cast = foot + sun * b.height
            cast_mask = np.zeros(shape, np.uint8)
            hull = cv2.convexHull(_px(np.vstack([foot, cast]), gsd))
            cv2.fillPoly(cast_mask, [hull], 1, cv2.LINE_8, _SHIFT)
            cv2.fillPoly(cast_mask, [_px(foot, gsd)], 0, cv2.LINE_8, _SHIFT)
            mask |= cast_mask
    return mask > 0


def make_two_dates(*, size_m=(600.0, 600.0), gsd_m: float = 0.5, dem_cell_m: float = 2.0,
                   relief_m: float = 20.0, center=DEFAULT_CENTER, crs: str = DEFAULT_CRS,
                   base_height_m: float = 30.0, scene=None, seed: int = 0,
                   change: DateChange | None = None) -> TwoDates:
    """Reference (date A) and other-date (B) worlds over the same terrain and content.

    Parameters
    ----------
    size_m, gsd_m, dem_cell_m, relief_m, center, crs, base_height_m, scene, seed
        As :func:`~data_synth.make_world` (date A's ortho is ``make_world``'s
        plus vehicles, before softening).
    change : DateChange or None
        How date B differs (default: ``DateChange()``).

    Returns
    -------
    TwoDates
    """
    ch = change or DateChange()
    g = generate_parts(size_m=size_m, gsd_m=gsd_m, dem_cell_m=dem_cell_m, relief_m=relief_m,
                       center=center, base_height_m=base_height_m, scene=scene, seed=seed)
    sun_a = (160.0, 50.0)
    ortho_a = paint_ortho(g.content, g.terrain, dem_cell_m, gsd_m, g.shape, g.rng,
                          sun_azimuth_deg=sun_a[0], sun_elevation_deg=sun_a[1],
                          water_mask=g.water).astype(np.float32)
    rng = np.random.default_rng([seed, 20031104])
    n_veh = int(ch.vehicles_per_km2 * g.w_m * g.h_m / 1e6)
    veh_a = _vehicles(g.content, n_veh, rng)
    keep = rng.random(len(veh_a)) < ch.vehicles_kept
    veh_b = np.vstack([veh_a[keep], _vehicles(g.content, n_veh - int(keep.sum()), rng)])

    # date B's content: the same buildings, roads and field outlines; other trees
    trees = g.content.trees
    stay = rng.random(len(trees)) >= ch.trees_lost
    n_new = int(ch.trees_new * len(trees))
    new = np.column_stack([rng.uniform(0, g.w_m, n_new), rng.uniform(0, g.h_m, n_new),
                           rng.uniform(2.0, 5.0, n_new)])
    trees_b = np.vstack([trees[stay] * [1.0, 1.0, ch.tree_growth], new])
    content_b = dataclasses.replace(g.content, trees=trees_b)
    ortho_b = paint_ortho(content_b, g.terrain, dem_cell_m, gsd_m, g.shape,
                          np.random.default_rng([seed, 1]), sun_azimuth_deg=ch.sun_azimuth_deg,
                          sun_elevation_deg=ch.sun_elevation_deg,
                          water_mask=g.water).astype(np.float32)
    # fields that keep their crop: date A's texture under date B's light (the ratio
    # of the two hill shadings, as paint_ortho shades); the others take date B's look
    labels = _field_labels(g.content, gsd_m, g.shape)
    n_fields = len(g.content.fields) + 1
    repaint = rng.random(n_fields) < ch.repaint_fraction
    repaint[0] = False
    sun_b = (ch.sun_azimuth_deg, ch.sun_elevation_deg)
    # what changed: lost and new trees; every tree and building shadow under another
    # sun; the trees that stay when they grew
    new_sun = sun_b != sun_a
    moved = stay if (new_sun or ch.tree_growth != 1.0) else np.zeros(len(trees), bool)
    changed_trees = np.vstack([trees[~stay | moved], trees_b[:int(stay.sum())][moved[stay]],
                               new])
    shadows = _shadow_mask(g.content if new_sun else dataclasses.replace(g.content, buildings=[]),
                           changed_trees, gsd_m, g.shape, [sun_a, sun_b] if new_sun else [sun_a])
    # trees and shadows come from date B's painting wherever either date has them
    same = ~repaint[labels] & ~shadows
    shade = [hillshade(g.terrain, dem_cell_m, az, el) / np.sin(np.radians(el))
             for az, el in (sun_a, sun_b)]
    relight = cv2.resize(np.clip(shade[1], 0.3, 1.6) / np.clip(shade[0], 0.3, 1.6),
                         g.shape[::-1], interpolation=cv2.INTER_LINEAR)
    keep_look = ortho_a * relight[..., None]
    ortho_b = np.where(same[..., None], keep_look, ortho_b * np.asarray(ch.season_rgb, np.float32))
    # permanent structure painted last on both dates, under each date's sun
    _draw_vehicles(ortho_a, veh_a, gsd_m, rng)
    _draw_vehicles(ortho_b, veh_b, gsd_m, rng)
    ortho_b = 255.0 * (np.clip(ortho_b * np.asarray(ch.sensor_gain, np.float32), 0, 255) / 255.0
                       ) ** ch.sensor_gamma
    if ch.reference_blur_m > 0:
        ortho_a = cv2.GaussianBlur(ortho_a, (0, 0), ch.reference_blur_m / gsd_m)

    imperm = shadows.copy()
    vmask = np.zeros(g.shape, np.uint8)
    for poly in _vehicle_polys(np.vstack([veh_a, veh_b]), gsd_m):
        cv2.fillPoly(vmask, [poly], 1, cv2.LINE_8, _SHIFT)
    imperm |= vmask > 0
    # interiors of repainted fields (their boundaries, 3 m either side, stay)
    edge = cv2.morphologyEx(labels, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0
    edge = cv2.dilate(edge.astype(np.uint8), np.ones((int(6 / gsd_m) | 1,) * 2, np.uint8)) > 0
    imperm |= repaint[labels] & ~edge

    dem = burn_buildings(g.terrain, g.content.buildings, dem_cell_m).astype(np.float32)
    frame = _scene_origin(g.ortho_tr, g.shape, dem, g.dem_tr, crs)
    meta = {"sun": {"azimuth_deg": sun_a[0], "elevation_deg": sun_a[1]},
            "generator": {"name": "data_synth.make_two_dates", "date": "A", "seed": seed,
                          "size_m": [g.w_m, g.h_m], "gsd_m": gsd_m,
                          "change": dataclasses.asdict(ch)}}
    u8 = lambda a: np.clip(a, 0, 255).astype(np.uint8)  # noqa: E731
    ref = World(u8(ortho_a), g.ortho_tr, dem, g.dem_tr, crs, frame, None, int(seed), meta)
    meta_b = {"sun": {"azimuth_deg": ch.sun_azimuth_deg, "elevation_deg": ch.sun_elevation_deg},
              "generator": dict(meta["generator"], date="B")}
    other = World(u8(ortho_b), g.ortho_tr, dem, g.dem_tr, crs, frame, None, int(seed), meta_b)
    return TwoDates(ref, other, imperm, ch)


def permanent_landmarks(two: TwoDates, database, *, feature_px: int = 21,
                        max_changed: float = 0.2) -> np.ndarray:
    """(N,) bool: landmarks whose feature patch is mostly unchanged between the dates.

    ``database`` is a landmark database built from ``two.reference``'s ortho;
    a landmark is permanent when at most ``max_changed`` of the
    ``feature_px`` x ``feature_px`` reference pixels around it are impermanent.
    """
    tf = ~two.reference.ortho_transform
    col, row = tf * (database.xyz[:, 0], database.xyz[:, 1])
    h = feature_px // 2
    frac = cv2.blur(two.impermanent.astype(np.float32), (feature_px, feature_px))
    c = np.clip(np.asarray(col, int), h, frac.shape[1] - h - 1)
    r = np.clip(np.asarray(row, int), h, frac.shape[0] - h - 1)
    return frac[r, c] <= max_changed
