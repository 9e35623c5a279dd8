"""Flight lines over a world: frames, navigation priors and the truth.

``make_flight`` lays N frames along a straight line through the world centre
(heading east-west along the world's longer side unless told), spaced for the
requested forward overlap, with attitude and position jitter; renders each frame
(:func:`data_synth.render.render_frame`) with effects and gross-error sources;
and writes beside the frames::

    frame_0000.tif ...   8-bit RGB (or gray) TIFF, no georeferencing
    camera.json          Camera.as_dict()
    nav.json             per frame: the GPS/INS-like prior (centre, attitude) + sigmas
    truth.json           per frame: the true pose in the fields of the georef result,
                         plus every planted gross-error event and where it shows

All angles in the JSON files are degrees, positions metres. ``center_crs`` is
(x, y, ellipsoidal height) in the world's CRS; ``center_enu`` the same point in
the world's local ENU frame (``frame``: crs + origin). Heading/pitch/roll follow
docs/conventions.md (relative to local north/NED); omega/phi/kappa are of the
rotation relative to the CRS *grid* axes (``R_cam_from_enu @
frame.rotation_enu_from_grid()``), as an OPK export in a projected CRS is.

References
----------
Fischler & Bolles (1981), Sec. IV.E: one frame from 4,000 ft with a 6 in lens;
the prior narrows the correlator's search (Sec. IV.A's input 6-tuples).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aerial_ldp.camera import (Camera, Pose, heading_pitch_roll, omega_phi_kappa,
                               rotation_from_heading_pitch_roll)
from aerial_ldp.errors import InputError
from data_synth.effects import Effects, apply_effects
from data_synth.gross import GrossOptions, add_clouds, plant_world_events
from data_synth.io import write_frame, write_json
from data_synth.render import ground_points, render_frame, trace_pixels
from data_synth.world import World

__all__ = ["Flight", "make_flight", "pose_record", "flight_poses"]

FORMAT = "aerial_ldp.flight/1"


@dataclass
class Flight:
    """What :func:`make_flight` made.

    Attributes
    ----------
    out_dir : Path or None
    camera : Camera
    names : list of str
        Frame file names, in flight order.
    poses : list of Pose
        True ``cam_from_world`` poses (local ENU).
    nav : dict
        The ``nav.json`` document.
    truth : dict
        The ``truth.json`` document.
    images : list of arrays or None
        The frames (kept in memory only when ``out_dir`` is None).
    world : World
        The world the frames were rendered from (with the planted changes).
    """

    out_dir: Path | None
    camera: Camera
    names: list[str]
    poses: list[Pose]
    nav: dict
    truth: dict
    images: list[np.ndarray] | None = None
    world: World | None = field(default=None, repr=False)


def pose_record(world: World, pose: Pose) -> dict:
    """The fields of a pose as the georeferencing result reports them (degrees, metres)."""
    frame = world.frame
    c_enu = pose.center
    c_crs = frame.crs_from_enu(c_enu[None])[0]
    lon, lat, hgt = frame.lonlat_from_enu(c_enu[None])[0]
    hpr = np.degrees(heading_pitch_roll(pose))
    R_grid = pose.R @ frame.rotation_enu_from_grid()
    opk = np.degrees(omega_phi_kappa(R_grid))
    return {
        "center_crs": c_crs.tolist(),
        "center_enu": c_enu.tolist(),
        "lat_deg": float(lat), "lon_deg": float(lon), "height_m": float(hgt),
        "heading_deg": float(hpr[0]), "pitch_deg": float(hpr[1]), "roll_deg": float(hpr[2]),
        "omega_deg": float(opk[0]), "phi_deg": float(opk[1]), "kappa_deg": float(opk[2]),
        "R_cam_from_world": pose.R.tolist(),
        "t_cam_from_world": pose.t.tolist(),
    }


def _tilt_roll(heading: float, oblique: float) -> float:
    """Roll (rad) that tilts the optical axis ``oblique`` to the right of the track."""
    if oblique == 0:
        return 0.0
    R = rotation_from_heading_pitch_roll([heading, 0.0, oblique])
    axis = R.T @ [0.0, 0.0, 1.0]
    right = np.array([np.cos(heading), -np.sin(heading), 0.0])
    return oblique if axis @ right > 0 else -oblique


def flight_poses(world: World, camera: Camera, frames: int, *, altitude_m: float,
                 heading_deg: float | None, oblique_deg: float, overlap: float,
                 jitter_deg: float, position_jitter_m: float, rng) -> tuple[list[Pose], float]:
    """True poses along the line; returns (poses, heading_deg)."""
    rng = np.random.default_rng(rng)
    l, b, r, t = world.bounds
    if heading_deg is None:
        heading_deg = 90.0 if (r - l) >= (t - b) else 0.0
    h = np.radians(heading_deg)
    along = np.array([np.sin(h), np.cos(h), 0.0])
    right = np.array([np.cos(h), -np.sin(h), 0.0])
    footprint = altitude_m * camera.height / camera.focal_px
    spacing = footprint * (1.0 - overlap)
    cross = -altitude_m * np.tan(np.radians(oblique_deg))
    roll0 = _tilt_roll(h, np.radians(oblique_deg))
    poses = []
    for i in range(frames):
        off = (i - (frames - 1) / 2) * spacing
        jit = rng.normal(0.0, position_jitter_m, 3) * [1.0, 1.0, 0.5]
        center = off * along + cross * right + [0.0, 0.0, altitude_m] + jit
        hpr = np.array([h, 0.0, roll0]) + np.radians(rng.normal(0.0, jitter_deg, 3))
        poses.append(Pose.from_center(rotation_from_heading_pitch_roll(hpr), center))
    return poses, float(heading_deg)


def _outline(camera: Camera, n: int = 5) -> np.ndarray:
    """(4n, 2) pixel centres around the image border, clockwise from the top-left corner."""
    W, H = camera.width, camera.height
    t = np.linspace(0.0, 1.0, n, endpoint=False)
    top = np.column_stack([0.5 + t * (W - 1), np.full(n, 0.5)])
    rgt = np.column_stack([np.full(n, W - 0.5), 0.5 + t * (H - 1)])
    bot = np.column_stack([W - 0.5 - t * (W - 1), np.full(n, H - 0.5)])
    lft = np.column_stack([np.full(n, 0.5), H - 0.5 - t * (H - 1)])
    return np.vstack([top, rgt, bot, lft])


def make_flight(
    world: World,
    out_dir=None,
    *,
    frames: int = 6,
    altitude_m: float = 1219.2,
    camera: Camera | None = None,
    oblique_deg: float = 0.0,
    overlap: float = 0.6,
    heading_deg: float | None = None,
    jitter_deg: float = 1.0,
    position_jitter_m: float = 5.0,
    nav_sigma_m: float = 20.0,
    nav_sigma_deg: float = 2.0,
    gross=None,
    effects: Effects | dict | None = None,
    landmarks=None,
    seed: int = 0,
) -> Flight:
    """Render a flight line over ``world`` and write frames, nav priors and truth.

    Parameters
    ----------
    world : World
    out_dir : path, optional
        Where to write the frames and JSON files; None keeps the frames in memory.
    frames : int
        Number of frames N along the line.
    altitude_m : float
        Flying height above the scene origin (the surface at the world centre),
        metres; 1219.2 m = 4,000 ft.
    camera : Camera, optional
        Defaults to ``Camera.aerial_default()`` (2000 x 2000 px, 6 in lens).
    oblique_deg : float
        Tilt of the optical axis off nadir, to the right of the track (degrees);
        the line is shifted left so the footprints stay over the world centre.
    overlap : float
        Forward overlap of consecutive nadir footprints, in [0, 1).
    heading_deg : float, optional
        Track direction, clockwise from north; None: along the world's longer side.
    jitter_deg, position_jitter_m : float
        Standard deviations of the true attitude (each angle) and position
        (horizontal; half of it vertically) about the ideal line.
    nav_sigma_m, nav_sigma_deg : float
        Standard deviations of the navigation prior's errors (GPS/INS-like).
    gross : dict or GrossOptions, optional
        Gross-error switches, e.g. ``{"built_over": 2, "decoys": 2, "clouds": 1}``.
    effects : Effects or dict, optional
        Scene/sensor effects for every frame (None: clean frames).
    landmarks : (M, 2) or (M, 3) array, optional
        CRS positions of the landmarks; world-level gross errors are planted at
        some of them (else at well-textured ortho points under the footprints).
    seed : int

    Returns
    -------
    Flight

    Raises
    ------
    InputError
        Bad arguments, or a line that does not fit in the world (names ``frames``).
    """
    if int(frames) != frames or frames < 1:
        raise InputError(f"`frames` must be a positive integer, got {frames!r}")
    if not 0 <= overlap < 1:
        raise InputError(f"`overlap` must be in [0, 1), got {overlap!r}")
    if not altitude_m > 0:
        raise InputError(f"`altitude_m` must be positive, got {altitude_m!r}")
    if not 0 <= abs(oblique_deg) < 60:
        raise InputError(f"`oblique_deg` must be within (-60, 60), got {oblique_deg!r}")
    camera = camera or Camera.aerial_default()
    gross = GrossOptions.from_any(gross)
    if effects is None:
        effects = Effects()
    elif isinstance(effects, dict):
        effects = Effects.from_dict(effects)
    seeds = np.random.SeedSequence(seed).spawn(5)
    r_layout, r_gross, r_nav, r_fx, r_cloud = (np.random.default_rng(s) for s in seeds)

    poses, heading = flight_poses(world, camera, int(frames), altitude_m=altitude_m,
                                  heading_deg=heading_deg, oblique_deg=oblique_deg,
                                  overlap=overlap, jitter_deg=jitter_deg,
                                  position_jitter_m=position_jitter_m, rng=r_layout)
    # every footprint must lie on the world
    outline = _outline(camera)
    footprints = []
    for i, pose in enumerate(poses):
        g = ground_points(world, camera, pose, outline)
        if not np.all(np.isfinite(g)):
            raise InputError(
                f"`frames`: frame {i} of {frames} leaves the world (line of "
                f"{(frames - 1) * altitude_m * camera.height / camera.focal_px * (1 - overlap):.0f} m "
                f"at heading {heading:.0f} deg); use fewer frames, more overlap or a bigger world")
        footprints.append(world.frame.crs_from_enu(g))
    allxy = np.vstack(footprints)[:, :2]
    box = (allxy[:, 0].min(), allxy[:, 1].min(), allxy[:, 0].max(), allxy[:, 1].max())

    original = world
    world, events = plant_world_events(world, gross, r_gross, within=box, candidates=landmarks)
    site_enu = {e.id: original.ground_enu([e.site_crs])[0] for e in events}

    root = None if out_dir is None else Path(out_dir)
    if root is not None:
        root.mkdir(parents=True, exist_ok=True)
    names, images, truth_frames, nav_frames, cloud_events = [], [], [], [], []
    for i, pose in enumerate(poses):
        name = f"frame_{i:04d}.tif"
        img, hits = render_frame(world, camera, pose, return_hits=True)
        img = apply_effects(img, effects, world=world, camera=camera, hits=hits, stage="scene")
        img, clouds, alpha = add_clouds(img, gross.clouds, r_cloud, radius_frac=gross.cloud_radius_px,
                                        first_id=len(cloud_events), frame=name)
        cloud_events += clouds
        img = apply_effects(img, effects, camera=camera, rng=r_fx, stage="sensor")
        if root is not None:
            write_frame(root / name, img)
        else:
            images.append(img)
        names.append(name)
        rec = {"frame": name, **pose_record(original, pose),
               "footprint_crs": footprints[i][::5].tolist(),
               "events": _visible(world, camera, pose, events, site_enu, alpha),
               "clouds": [c.id for c in clouds],
               "cloud_coverage": float((alpha > 0.5).mean())}
        truth_frames.append(rec)
        nav_frames.append(_nav_record(original, pose, name, r_nav, nav_sigma_m, nav_sigma_deg))

    frame_doc = world.frame.as_dict()
    common = {"format": FORMAT, "crs": world.crs, "frame": frame_doc,
              "world": None if original.root is None else str(original.root),
              "camera": camera.as_dict(), "seed": int(seed)}
    nav = {**common, "sigma_center_m": [nav_sigma_m] * 3, "sigma_attitude_deg": [nav_sigma_deg] * 3,
           "frames": nav_frames}
    truth = {**common, "altitude_m": altitude_m, "heading_deg": heading, "overlap": overlap,
             "oblique_deg": oblique_deg, "effects": effects.as_dict(), "gross": gross.as_dict(),
             "events": [e.as_dict() for e in events] + [c.as_dict() for c in cloud_events],
             "frames": truth_frames}
    if root is not None:
        write_json(root / "camera.json", camera.as_dict())
        write_json(root / "nav.json", nav)
        write_json(root / "truth.json", truth)
    return Flight(root, camera, names, poses, nav, truth, None if root is not None else images,
                  world)


def _nav_record(world: World, pose: Pose, name: str, rng, sigma_m: float, sigma_deg: float) -> dict:
    c = pose.center + rng.normal(0.0, sigma_m, 3)
    hpr = np.degrees(heading_pitch_roll(pose)) + rng.normal(0.0, sigma_deg, 3)
    return {"frame": name, "center_crs": world.frame.crs_from_enu(c[None])[0].tolist(),
            "center_enu": c.tolist(), "heading_deg": float(hpr[0]), "pitch_deg": float(hpr[1]),
            "roll_deg": float(hpr[2]), "sigma_center_m": [sigma_m] * 3,
            "sigma_attitude_deg": [sigma_deg] * 3}


def _visible(world: World, camera: Camera, pose: Pose, events, site_enu: dict,
             cloud_alpha: np.ndarray) -> list[dict]:
    """World events whose site projects into this frame, with pixel and occlusion."""
    out = []
    if not events:
        return out
    ids = [e.id for e in events]
    X = np.array([site_enu[i] for i in ids])
    uv = camera.project(X, pose)
    inside = camera.contains(uv)
    if not inside.any():
        return out
    hits = trace_pixels(world, camera, pose, uv[inside])
    depth_site = pose.transform(X[inside])[:, 2]
    seen = uv[inside]
    # NaN (no hit) compares False: a site whose ray meets nothing is not occluded
    occluded = hits.depth < depth_site - 1.0
    col = np.minimum(seen[:, 0].astype(int), camera.width - 1)
    row = np.minimum(seen[:, 1].astype(int), camera.height - 1)
    under_cloud = cloud_alpha[row, col] > 0.5
    return [{"id": eid, "pixel": [float(u), float(v)], "occluded": bool(o), "under_cloud": bool(c)}
            for eid, (u, v), o, c in zip(np.asarray(ids, dtype=object)[inside], seen, occluded,
                                         under_cloud, strict=True)]
