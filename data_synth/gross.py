"""Gross-error sources: what makes a correlator report a wrong match.

Each source is switchable (a count in :class:`GrossOptions`) and every planted
instance is a :class:`GrossEvent` written into the flight's ``truth.json``:

* ``built_over`` -- a new building (with cast shadow) now stands at a site:
  the ortho and the surface model change there after the landmark chips were
  cut, so the landmark's chip no longer matches the scene;
* ``removed`` -- what stood at a site is gone: a disc around it is in-painted
  flat (no texture) and the surface flattened to the local ground;
* ``decoy`` -- repeated structure: the scene around a site, as far as the
  matcher's largest template reaches (:func:`decoy_cover_m`), is copied a few
  tens of metres away inside the landmark's search window, so correlation
  finds two equally good peaks (optionally the true site is also half in a
  cloud's shadow, so the copy wins);
* ``cloud`` -- per frame, soft cumulus blobs occlude parts of the image (image
  space: they float between camera and ground).

World changes (the first three) return a *new* World (arrays copied); the
original stays untouched, as the landmark database built from it does.

References
----------
Fischler & Bolles (1981), Sec. IV.E: "three gross errors were made by the
correlation feature detector"; Sec. I: gross errors vs. measurement noise.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import cv2
import numpy as np

from aerial_ldp.errors import InputError
from data_synth.imagery import Building, burn_buildings, draw_building
from data_synth.world import World

__all__ = ["GrossOptions", "GrossEvent", "pick_sites", "plant_built_over", "plant_removed",
           "plant_decoys", "decoy_cover_m", "plant_at_sites", "add_clouds", "plant_world_events"]

KINDS = ("built_over", "removed", "decoy", "cloud")


@dataclass(frozen=True)
class GrossOptions:
    """How many instances of each gross-error source to plant (0 = off).

    ``built_over``, ``removed`` and ``decoys`` are per flight (sites chosen among
    the given landmarks, or among well-textured ortho points inside the
    flight's footprints); ``clouds`` is per frame.
    """

    built_over: int = 0
    removed: int = 0
    decoys: int = 0
    clouds: int = 0
    site_radius_m: float = 8.0
    decoy_offset_m: tuple[float, float] | None = None  # None: just beyond the cover
    decoy_cover_m: float | None = None  # None: decoy_cover_m(), the matcher's template reach
    decoy_shade: float = 0.0  # > 0: shadow over part of the true site (the copy scores higher)
    cloud_radius_px: tuple[float, float] = (0.04, 0.12)  # fraction of the image diagonal

    def __post_init__(self) -> None:
        for name in ("built_over", "removed", "decoys", "clouds"):
            v = getattr(self, name)
            if int(v) != v or v < 0:
                raise InputError(f"`{name}` must be a non-negative integer, got {v!r}")

    @classmethod
    def from_any(cls, value) -> "GrossOptions":
        if value is None:
            return cls()
        if isinstance(value, GrossOptions):
            return value
        if isinstance(value, dict):
            unknown = set(value) - {f.name for f in dataclasses.fields(cls)}
            if unknown:
                raise InputError(f"`gross` has unknown switches {sorted(unknown)}")
            return cls(**value)
        raise InputError(f"`gross` must be a dict or GrossOptions, got {type(value).__name__}")

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass
class GrossEvent:
    """One planted gross-error source.

    ``site_crs`` is the (x, y) CRS position it was planted at (for a decoy the
    copied site; ``details['copy_crs']`` is where the copy went); ``radius_m``
    the radius of the changed area. Clouds carry pixel geometry in ``details``.
    """

    id: str
    kind: str
    site_crs: list[float] | None
    radius_m: float
    details: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def pick_sites(world: World, n: int, rng, *, within=None, candidates=None,
               min_separation_m: float = 60.0) -> np.ndarray:
    """(n, 2) CRS sites: among ``candidates`` (e.g. landmark positions), else
    well-textured ortho corners, inside the ``within`` box (l, b, r, t) if given.
    """
    rng = np.random.default_rng(rng)
    if n == 0:
        return np.zeros((0, 2))
    if candidates is None:
        gray = world.ortho if world.ortho.ndim == 2 else cv2.cvtColor(world.ortho, cv2.COLOR_RGB2GRAY)
        step = max(1, int(round(2.0 / world.gsd_m)))
        small = gray[::step, ::step]
        corners = cv2.goodFeaturesToTrack(small, 4000, 0.01, 10)
        if corners is None:
            raise InputError("`world` has no textured points to plant gross errors at")
        px = (corners[:, 0, :] + 0.5) * step
        candidates = world.crs_of_ortho_pixel(px)
    cand = np.asarray(candidates, dtype=float)[:, :2]
    if within is not None:
        l, b, r, t = within
        m = 40.0
        ok = (cand[:, 0] > l + m) & (cand[:, 0] < r - m) & (cand[:, 1] > b + m) & (cand[:, 1] < t - m)
        cand = cand[ok]
    order = rng.permutation(len(cand))
    chosen: list[np.ndarray] = []
    for i in order:  # greedy thinning of a handful of sites
        p = cand[i]
        if all(np.hypot(*(p - q)) >= min_separation_m for q in chosen):
            chosen.append(p)
            if len(chosen) == n:
                break
    if len(chosen) < n:
        raise InputError(f"only {len(chosen)} separated sites found for {n} gross errors; "
                         "plant fewer or use a bigger area")
    return np.array(chosen)


def _window(world: World, xy, radius_m: float):
    col, row = world.ortho_pixel([xy])[0]
    r = int(np.ceil(radius_m / world.gsd_m)) + 2
    h, w = world.ortho.shape[:2]
    x0, y0 = max(int(col) - r, 0), max(int(row) - r, 0)
    x1, y1 = min(int(col) + r + 1, w), min(int(row) + r + 1, h)
    return x0, y0, x1, y1, col, row


def _dem_window(world: World, xy, radius_m: float):
    inv = ~world.dem_transform
    col, row = inv @ (xy[0], xy[1])
    r = int(np.ceil(radius_m / world.dem_cell_m)) + 2
    h, w = world.dem.shape
    x0, y0 = max(int(col) - r, 0), max(int(row) - r, 0)
    x1, y1 = min(int(col) + r + 1, w), min(int(row) + r + 1, h)
    return x0, y0, x1, y1, col, row


def _sun_shadow(world: World) -> np.ndarray:
    sun = (world.meta or {}).get("sun") or {"azimuth_deg": 160.0, "elevation_deg": 50.0}
    az = np.radians(sun["azimuth_deg"])
    return np.array([-np.sin(az), np.cos(az)]) / np.tan(np.radians(sun["elevation_deg"]))


def plant_built_over(world: World, sites, rng, *, first_id: int = 0):
    """A new building over each site; returns (new World, events)."""
    rng = np.random.default_rng(rng)
    ortho, dem = world.ortho.copy(), world.dem.copy()
    events = []
    shadow = _sun_shadow(world)
    for k, xy in enumerate(np.asarray(sites, float).reshape(-1, 2)):
        width, length = rng.uniform(12, 20), rng.uniform(16, 28)
        height = float(rng.uniform(8, 20))
        angle = float(rng.uniform(0, np.pi))
        roof = tuple(int(v) for v in rng.integers(60, 200, 3))
        reach = np.hypot(width, length) / 2 + height * np.hypot(*shadow) + 2
        x0, y0, x1, y1, col, row = _window(world, xy, reach)
        sub = ortho[y0:y1, x0:x1].astype(np.float32)
        if sub.ndim == 2:
            sub = np.repeat(sub[..., None], 3, axis=2)
        g = world.gsd_m
        b = Building((col - x0) * g, (row - y0) * g, width, length, angle, height, roof)
        draw_building(sub, b, g, shadow)
        sub = np.clip(sub, 0, 255).astype(np.uint8)
        ortho[y0:y1, x0:x1] = sub if ortho.ndim == 3 else cv2.cvtColor(sub, cv2.COLOR_RGB2GRAY)
        dx0, dy0, dx1, dy1, dcol, drow = _dem_window(world, xy, reach)
        c = world.dem_cell_m
        bd = Building((dcol - dx0) * c, (drow - dy0) * c, width, length, angle, height, roof)
        dem[dy0:dy1, dx0:dx1] = burn_buildings(dem[dy0:dy1, dx0:dx1], [bd], c)
        events.append(GrossEvent(f"built_over-{first_id + k}", "built_over", [float(v) for v in xy],
                                 float(np.hypot(width, length) / 2),
                                 {"width_m": float(width), "length_m": float(length),
                                  "height_m": height, "angle_deg": float(np.degrees(angle))}))
    return world.replace(ortho=ortho, dem=dem), events


def plant_removed(world: World, sites, rng, *, radius_m: float = 8.0, first_id: int = 0):
    """In-paint a flat disc of ``radius_m`` at each site; returns (new World, events)."""
    ortho, dem = world.ortho.copy(), world.dem.copy()
    events = []
    for k, xy in enumerate(np.asarray(sites, float).reshape(-1, 2)):
        x0, y0, x1, y1, col, row = _window(world, xy, 2.5 * radius_m)
        sub = ortho[y0:y1, x0:x1]
        mask = np.zeros(sub.shape[:2], np.uint8)
        cv2.circle(mask, (int(round(col - x0)), int(round(row - y0))),
                   int(round(radius_m / world.gsd_m)), 255, -1)
        filled = cv2.inpaint(np.ascontiguousarray(sub), mask, 5, cv2.INPAINT_TELEA)
        # in-painting keeps edges; smooth inside the disc to take the structure away
        smooth = cv2.GaussianBlur(filled, (0, 0), radius_m / world.gsd_m / 2)
        a = cv2.GaussianBlur(mask.astype(np.float32) / 255, (0, 0), 1.0)
        a = a[..., None] if sub.ndim == 3 else a
        ortho[y0:y1, x0:x1] = np.clip(smooth * a + sub * (1 - a), 0, 255).astype(np.uint8)
        dx0, dy0, dx1, dy1, dcol, drow = _dem_window(world, xy, 2.5 * radius_m)
        dsub = dem[dy0:dy1, dx0:dx1]
        yy, xx = np.mgrid[dy0:dy1, dx0:dx1] + 0.5
        inside = np.hypot(xx - dcol, yy - drow) * world.dem_cell_m <= radius_m + world.dem_cell_m
        ground = float(np.percentile(dsub, 10))
        dsub[inside] = np.minimum(dsub[inside], ground)
        events.append(GrossEvent(f"removed-{first_id + k}", "removed", [float(v) for v in xy],
                                 float(radius_m), {}))
    return world.replace(ortho=ortho, dem=dem), events


def decoy_cover_m(camera=None, altitude_m: float | None = None, options=None) -> float:
    """Ground radius (m) a decoy must copy to fill every template the matcher correlates.

    The matcher (:class:`aerial_ldp.frontend.MatchOptions`) correlates a
    ``template_px`` template at full resolution and, for wide windows, a
    ``coarse_template_px`` one (rounded up to a multiple of the level's factor,
    placed to within half a factor) at 1/2 ... 1/``max_downsample``. A copy
    that the correlator cannot tell from the landmark must cover the largest of
    them at any heading: its half-diagonal, at the frame's ground resolution.

    Parameters
    ----------
    camera : Camera or None
        Default: ``Camera.aerial_default()`` (6 in lens, 2000 x 2000 px).
    altitude_m : float or None
        Height above the ground; default 4,000 ft (the Sec. IV.E flight).
    options : MatchOptions or None
        Default: the matcher's defaults.

    Returns
    -------
    float
        The radius (m); 27.6 m + 1.2 m rounding margin for the defaults
        (64 px coarse template at 0.61 m/px).

    References
    ----------
    Fischler & Bolles (1981), Sec. IV.E (landmarks located by correlation).
    """
    from aerial_ldp.camera import FEET, Camera
    from aerial_ldp.frontend.match_options import MatchOptions

    camera = camera or Camera.aerial_default()
    opt = options or MatchOptions()
    altitude = 4000 * FEET if altitude_m is None else float(altitude_m)
    gsd = altitude / camera.focal_px
    f = int(opt.max_downsample)
    side = max(int(opt.template_px), -(-int(opt.coarse_template_px) // f) * f)
    return float(side * gsd / np.sqrt(2) + f / 2 * gsd)


def _decoy_offsets(cover_m: float, feather_m: float) -> tuple[float, float]:
    """Offsets that keep the copy off the true site's footprint yet near it.

    The copy (``cover_m + feather_m``) must not touch the site's own footprint
    (``cover_m``), and should lie well inside a search window of a prior with
    tens of metres of error (Sec. IV.E: ~120-150 m half-widths).
    """
    near = 2 * cover_m + feather_m + 2.0
    return near, near + 20.0


def plant_decoys(world: World, sites, rng, *, radius_m: float = 8.0,
                 offset_m: tuple[float, float] | None = None, first_id: int = 0,
                 cover_m: float | None = None, feather_m: float | None = None,
                 shade: float = 0.0):
    """Copy the scene around each site nearby: a look-alike the correlator can confuse.

    Parameters
    ----------
    world : World
    sites : (K, 2) array
        CRS positions of the landmarks to imitate.
    rng : seed or Generator
    radius_m : float
        The site's own radius: the copy covers at least this.
    offset_m : (2,) floats or None
        Range of the copy's distance from the site. Default: just beyond the
        footprint, ``2 cover + feather + 2`` m to 20 m more (65-85 m for the
        defaults), inside the search window of a prior off by tens of metres.
        An explicit range that would let the copy overwrite the site's
        footprint raises.
    first_id : int
    cover_m : float or None
        Radius copied at full weight. Default :func:`decoy_cover_m` (the
        matcher's largest template at the Sec. IV.E camera and altitude);
        0 gives the old small disc (``1.5 radius_m``, feathered).
    feather_m : float or None
        Width of the blend into the surroundings outside ``cover_m``.
        Default ``max(0.5 radius_m, 0.2 cover)``.
    shade : float
        0 (off) to 0.9: also cast a soft shadow (a cloud's) over one side of
        the *true* site, darkening it by this fraction, so that the copy
        correlates better than the landmark itself.

    Returns
    -------
    (World, list of GrossEvent)
        ``site_crs`` the imitated site, ``details['copy_crs']`` the copy's
        centre, ``offset_m``, ``cover_m``, ``feather_m`` and ``shade``.

    Raises
    ------
    InputError
        ``offset_m`` too small for the cover, ``shade`` out of range, or a site
        with no room for its copy on the ortho.

    References
    ----------
    Fischler & Bolles (1981), Sec. IV.E: gross errors of the correlation
    feature detector; repeated structure is one of their causes.
    """
    rng = np.random.default_rng(rng)
    if not 0.0 <= shade <= 0.9:
        raise InputError(f"`shade` must be in [0, 0.9], got {shade!r}")
    cover = decoy_cover_m() if cover_m is None else float(cover_m)
    inner = max(float(radius_m), cover)
    feather = max(0.5 * radius_m, 0.2 * cover) if feather_m is None else float(feather_m)
    if cover == 0 and feather_m is None:  # the original small disc
        feather = 0.5 * radius_m
    outer = inner + feather
    if offset_m is None:
        offset_m = _decoy_offsets(inner, feather)
    elif cover > 0 and offset_m[0] < 2 * inner + feather:
        raise InputError(f"`offset_m` starts at {offset_m[0]} m, but a copy of radius "
                         f"{outer:.1f} m would overwrite the site's own {inner:.1f} m footprint "
                         f"(need >= {2 * inner + feather:.1f} m)")
    ortho = world.ortho.copy()
    events = []
    r_px = int(np.ceil(outer / world.gsd_m))
    h, w = ortho.shape[:2]
    yy, xx = np.mgrid[-r_px:r_px + 1, -r_px:r_px + 1]
    rr = np.hypot(xx, yy) * world.gsd_m
    a = np.clip((outer - rr) / feather, 0, 1).astype(np.float32) if feather > 0 else (
        (rr <= inner).astype(np.float32))
    a = a[..., None] if ortho.ndim == 3 else a
    for k, xy in enumerate(np.asarray(sites, float).reshape(-1, 2)):
        # a few dozen evenly spread directions (random phase); a random one that fits
        dist = rng.uniform(*offset_m)
        ang = rng.uniform(0, 2 * np.pi) + np.linspace(0, 2 * np.pi, 32, endpoint=False)
        dst_all = np.asarray(xy) + dist * np.column_stack([np.cos(ang), np.sin(ang)])
        (sc, sr), = np.round(world.ortho_pixel([xy])).astype(int)
        dcr = np.round(world.ortho_pixel(dst_all)).astype(int)
        fits = ((dcr.min(axis=1) - r_px >= 0) & (dcr[:, 0] + r_px < w) & (dcr[:, 1] + r_px < h)
                & (min(sc, sr) - r_px >= 0) & (sc + r_px < w) & (sr + r_px < h))
        if not fits.any():
            raise InputError(f"`sites`: decoy {k} at {list(xy)} is too close to the ortho's edge "
                             f"for a {outer:.0f} m copy {dist:.0f} m away")
        dc, dr = dcr[rng.choice(np.flatnonzero(fits))]
        src = world.ortho[sr - r_px:sr + r_px + 1, sc - r_px:sc + r_px + 1].astype(np.float32)
        dst = ortho[dr - r_px:dr + r_px + 1, dc - r_px:dc + r_px + 1].astype(np.float32)
        ortho[dr - r_px:dr + r_px + 1, dc - r_px:dc + r_px + 1] = np.clip(
            src * a + dst * (1 - a), 0, 255).astype(np.uint8)
        copy_xy = world.crs_of_ortho_pixel([[dc, dr]])[0]
        details = {"copy_crs": [float(v) for v in copy_xy], "offset_m": float(dist),
                   "cover_m": float(inner), "feather_m": float(feather), "shade": float(shade)}
        if shade > 0:
            details["shade_crs"] = _shade_site(world, ortho, xy, inner, shade, rng)
        events.append(GrossEvent(f"decoy-{first_id + k}", "decoy", [float(v) for v in xy],
                                 float(inner), details))
    return world.replace(ortho=ortho), events


def _shade_site(world: World, ortho: np.ndarray, xy, cover_m: float, shade: float, rng) -> list:
    """Darken one side of the site in place (a soft disc of half the cover); its CRS centre.

    A uniform darkening would not change a normalised correlation; a shadow
    over part of the footprint does, so the clean copy wins.
    """
    ang = rng.uniform(0, 2 * np.pi)
    centre = np.asarray(xy, float) + 0.5 * cover_m * np.array([np.cos(ang), np.sin(ang)])
    x0, y0, x1, y1, col, row = _window(world, centre, cover_m)
    yy, xx = np.mgrid[y0:y1, x0:x1] + 0.5
    d = np.hypot(xx - col, yy - row) * world.gsd_m
    m = np.clip((0.6 * cover_m - d) / (0.2 * cover_m), 0, 1).astype(np.float32)
    m = m[..., None] if ortho.ndim == 3 else m
    sub = ortho[y0:y1, x0:x1].astype(np.float32)
    ortho[y0:y1, x0:x1] = np.clip(sub * (1 - shade * m), 0, 255).astype(np.uint8)
    return [float(v) for v in centre]


def plant_world_events(world: World, options: GrossOptions, rng, *, within=None,
                       candidates=None):
    """All world-level sources of ``options``; returns (changed World, events)."""
    rng = np.random.default_rng(rng)
    n = options.built_over + options.removed + options.decoys
    if n == 0:
        return world, []
    sites = pick_sites(world, n, rng, within=within, candidates=candidates)
    return plant_at_sites(world, sites, options, rng)


def plant_at_sites(world: World, sites, options: GrossOptions, rng):
    """Plant ``options``' built-over, removed and decoy sources at ``sites``, in that order.

    ``sites`` holds ``built_over + removed + decoys`` rows (from :func:`pick_sites`);
    returns (changed World, events).
    """
    events: list[GrossEvent] = []
    nb, nr = options.built_over, options.removed
    if nb:
        world, ev = plant_built_over(world, sites[:nb], rng)
        events += ev
    if nr:
        world, ev = plant_removed(world, sites[nb:nb + nr], rng, radius_m=options.site_radius_m)
        events += ev
    if options.decoys:
        world, ev = plant_decoys(world, sites[nb + nr:], rng, radius_m=options.site_radius_m,
                                 offset_m=options.decoy_offset_m, cover_m=options.decoy_cover_m,
                                 shade=options.decoy_shade)
        events += ev
    return world, events


def add_clouds(image: np.ndarray, n: int, rng, *, radius_frac=(0.04, 0.12), first_id: int = 0,
               frame: str | None = None):
    """Composite ``n`` soft clouds onto a frame; returns (image, events, (H, W) alpha)."""
    rng = np.random.default_rng(rng)
    H, W = image.shape[:2]
    alpha = np.zeros((H, W), np.float32)
    events = []
    diag = np.hypot(W, H)
    for k in range(n):
        r = rng.uniform(*radius_frac) * diag
        cx, cy = rng.uniform(0.15 * W, 0.85 * W), rng.uniform(0.15 * H, 0.85 * H)
        # a lumpy blob: a few overlapping discs, then blurred edges
        blob = np.zeros((H, W), np.float32)
        for _ in range(5):
            ox, oy = rng.normal(0, 0.35 * r, 2)
            cv2.circle(blob, (int(cx + ox), int(cy + oy)), int(r * rng.uniform(0.5, 0.9)), 1.0, -1)
        blob = cv2.GaussianBlur(blob, (0, 0), 0.15 * r)
        alpha = np.maximum(alpha, np.clip(blob * 1.3, 0, 0.97))
        events.append(GrossEvent(f"cloud-{first_id + k}", "cloud", None, 0.0,
                                 {"frame": frame, "center_px": [float(cx), float(cy)],
                                  "radius_px": float(r)}))
    if n:
        shade = 225 + 20 * alpha
        a = alpha[..., None] if image.ndim == 3 else alpha
        s = shade[..., None] if image.ndim == 3 else shade
        image = np.clip(image * (1 - a) + s * a, 0, 255).astype(np.uint8)
        cover = float((alpha > 0.5).mean())
        for e in events:
            e.details["frame_coverage"] = cover
    return image, events, alpha
