"""The ODM flight of ``../shared/real/orthority_ngi_qb2/odm`` as matcher test cases.

Four DJI frames of a 2019 UAV flight (30 deg oblique, four viewing directions)
with OpenSfM poses, a Brown lens and an ODM DSM (its ``SOURCE.md``), matched
against orthos of the flight's other frames: a test of viewing direction and
relief, and of the frames as a drone writes them (distorted, EXIF and DJI
XMP navigation). Read in place, never copied.

References
----------
Fischler & Bolles (1981), Sec. IV.E (a real frame against reference imagery).
"""

from __future__ import annotations

from functools import partial
from pathlib import Path

import cv2
import numpy as np
import rasterio
from pyproj import Transformer

from aerial_ldp.camera import Camera, Pose
from aerial_ldp.frontend.predict import NavPrior
from aerial_ldp.geo.frame import LocalFrame
from aerial_ldp.io.raster import read_raster, to_gray
from pipelines.real_geometry import line_of_sight, mosaic_line_of_sight, mosaic_ortho, orthorectify
from pipelines.real_pairs import RealCase, real_root, write_reference

__all__ = ["odm_cases", "soften_ortho", "write_odm_reference", "ODM_PAIRS",
           "ODM_ATTITUDE_SIGMA_DEG", "SOFT_BLUR_M"]

_ODM = "orthority_ngi_qb2/odm"
# the DJI gimbal's attitude accuracy, which its EXIF does not give (its heading, pitch
# and roll lie within 1.5 deg of the OpenSfM poses: tests/io/test_navigation.py)
ODM_ATTITUDE_SIGMA_DEG = 2.0
ODM_PAIRS = (("100_0005_0136", "100_0005_0142"), ("100_0005_0142", "100_0005_0136"),
             ("100_0005_0140", "100_0005_0142"), ("100_0005_0018", "100_0005_0136"))


def odm_cases(root: Path | None = None, *, gsd: float = 0.25, mosaic: bool = True,
              stored: bool = True, exif_prior: bool = False,
              calibration: str = "opensfm", soft: bool = False) -> list[RealCase]:
    """DJI frames (2019, 30 deg oblique, four viewing directions) against an
    ortho of the flight's other frames on the ODM DSM.

    ``mosaic=True``: each frame against the mosaic of the other three
    (:func:`mosaic_ortho`: each cell from the frame that sees it nearest to
    vertically), as a user's reference ortho of a flight is made; ``False``:
    the pairs of :data:`ODM_PAIRS`, each frame against the ortho of one other
    frame (a single 30 deg oblique view: a part of the frame, the far side of
    every roof and tree).

    ``stored=True``: each frame as a user has it, read as ``aerial-ldp
    georef`` reads it: the stored file (distorted) and the camera of
    ``reconstruction.json`` through
    :func:`aerial_ldp.io.camera_file.read_camera`. ``False``: the frame
    undistorted (``cv2.undistort``) to the pinhole of the same focal length,
    which crops its periphery (0018: 15 landmarks in view instead of 36).
    ``exif_prior=True`` (stored, mosaic): also the frame's own EXIF prior
    (:func:`aerial_ldp.io.navigation.read_exif_nav`: RTK GPS with its sigmas
    raised to georef's ``nav_sigma_min_m``, gimbal angles with
    :data:`ODM_ATTITUDE_SIGMA_DEG`, heights as ODM takes them) as
    :attr:`RealCase.nav`; names ``odm-exif ...``. ``calibration="dji"`` (with
    ``exif_prior``): each frame's camera read from the frame itself, DJI's
    factory calibration in its XMP (``--camera FRAME``), not OpenSfM's
    self-calibration; names ``odm-dji ...``. ``calibration="exif"``: the
    approximate camera of the frame's EXIF focal length (principal point at the
    centre, no distortion: what a frame without a factory calibration gives);
    names ``odm-approx ...``. ``soft=True`` (mosaic): each mosaic made what a
    national ortho of another sensor is against a UAV frame
    (:func:`soften_ortho`); names ``odm-soft ...``.

    The references are made from the undistorted frames; OpenSfM's world is
    the topocentric ENU frame at ``reference_lla``, which is the local ENU
    frame of the DSM's CRS at that point (heights above the ellipsoid,
    reference altitude 0).
    """
    import json

    if soft and (not mosaic or exif_prior):
        raise ValueError("`soft` needs `mosaic`, and not `exif_prior`")
    if exif_prior and not (stored and mosaic):
        raise ValueError("`exif_prior` needs `stored` and `mosaic`")
    if calibration not in ("opensfm", "dji", "exif") or (calibration != "opensfm"
                                                        and not exif_prior):
        raise ValueError("`calibration` is 'opensfm', or 'dji' or 'exif' with `exif_prior`")
    root = root or real_root()
    d = root / _ODM
    rec = json.loads((d / "opensfm" / "reconstruction.json").read_text())[0]
    cam = next(iter(rec["cameras"].values()))
    w, h = int(cam["width"]), int(cam["height"])
    size = max(w, h)
    f = cam["focal_x"] * size
    cx, cy = w / 2 - 0.5 + cam["c_x"] * size, h / 2 - 0.5 + cam["c_y"] * size
    K = np.array([[f, 0, cx], [0, f, cy], [0, 0, 1.0]])
    dist = np.array([cam["k1"], cam["k2"], cam["p1"], cam["p2"], cam["k3"]])
    camera = Camera(w, h, f, np.array([cx + 0.5, cy + 0.5]))
    dsm = read_raster(d / "odm_dem" / "dsm.tif", what="DSM")
    ref = rec["reference_lla"]
    e0, n0 = Transformer.from_crs("EPSG:4326", dsm.crs, always_xy=True).transform(
        ref["longitude"], ref["latitude"])
    local = LocalFrame(dsm.crs.to_wkt(), np.array([e0, n0, float(ref["altitude"])]))
    frames = {}
    for name, shot in rec["shots"].items():
        with rasterio.open(d / "images" / f"{name}.tif") as ds:
            img = to_gray(ds.read())
        undist = cv2.undistort(img, K, dist)
        pose = Pose(cv2.Rodrigues(np.asarray(shot["rotation"], float))[0],
                    np.asarray(shot["translation"], float))
        frames[name] = (undist, pose)

    def projector(pose):
        def project(X):
            uv = camera.project(local.enu_from_crs(np.asarray(X, float)), pose)
            z = pose.transform(local.enu_from_crs(np.asarray(X, float)))[:, 2]
            uv[z <= 0] = np.nan
            return uv
        return project

    # the target frames: name -> (grey frame, its camera, its EXIF prior or None)
    targets = {n: (frames[n][0], camera, None) for n in frames}
    if stored:
        from aerial_ldp.georef.context import GeorefOptions
        from aerial_ldp.camera import IntrinsicsPrior
        from aerial_ldp.io.camera_file import camera_sigma_of, read_camera
        from aerial_ldp.io.navigation import read_exif_nav
        from aerial_ldp.io.raster import read_frame

        recon = read_camera(d / "opensfm" / "reconstruction.json")
        paths = {n: d / "images" / f"{n}.tif" for n in sorted(frames)}
        nav = {}
        if exif_prior:
            # as georef takes them: the RTK sigmas (1 cm) raised to nav_sigma_min_m
            entries = read_exif_nav(list(paths.values()), height_reference="ellipsoidal").entries(
                dsm.crs.to_wkt(), sigma_hpr_deg=ODM_ATTITUDE_SIGMA_DEG,
                sigma_min_m=GeorefOptions().nav_sigma_min_m)
            nav = {n: NavPrior.from_nav(entries[n], local) for n in paths}
        cams = {n: recon for n in paths}
        sigma = {}
        if calibration in ("dji", "exif"):
            import warnings

            from aerial_ldp.io.camera_file import camera_from_exif

            with warnings.catch_warnings():
                # rasterio: no geotransform; ours: the camera's caveat (measured here)
                warnings.simplefilter("ignore")
                sources = {n: camera_from_exif(p, factory=calibration == "dji")
                           for n, p in paths.items()}
                cams = {n: src.camera for n, src in sources.items()}
            # as georef takes a camera file's uncertainty (--camera-sigma's default)
            sigma = {n: IntrinsicsPrior(**camera_sigma_of(src)) for n, src in sources.items()}
        targets = {n: (read_frame(p, cams[n]), cams[n], nav.get(n)) for n, p in paths.items()}
    bounds = dsm.bounds()
    references = []  # (case name, target frame, reference ortho, its line of sight, note)
    how = ("the frame as stored, " if stored else "the frame undistorted, ") + (
        "its EXIF prior" if exif_prior else "priors drawn about the truth") + (
        {"dji": ", DJI's factory calibration",
         "exif": ", the approximate camera of its EXIF focal length"}.get(calibration, ""))
    if mosaic:
        for target in sorted(frames):
            others = [n for n in sorted(frames) if n != target]
            projectors = [projector(frames[n][1]) for n in others]
            ortho, source = mosaic_ortho([frames[n][0] for n in others], projectors,
                                         [local.crs_from_enu(frames[n][1].center[None])[0]
                                          for n in others],
                                         dsm, bounds, gsd, dsm.crs,
                                         "ODM mosaic of " + ", ".join(n[-4:] for n in others))
            kind = {"dji": "odm-dji", "exif": "odm-approx"}.get(
                calibration, "odm-exif" if exif_prior else "odm-soft" if soft else "odm")
            what = "the mosaic ortho of the flight's other frames"
            if soft:
                ortho = soften_ortho(ortho)
                what += f", softened ({SOFT_BLUR_M:g} m blur, another sensor's response)"
            references.append((f"{kind} {target[-4:]}<-mosaic",
                               target, ortho,
                               mosaic_line_of_sight(projectors, source, ortho.transform),
                               f"DJI frame vs {what} ({how})"))
    else:
        for target, source in ODM_PAIRS:
            img_s, pose_s = frames[source]
            ortho = orthorectify(img_s, projector(pose_s), dsm, None, bounds, gsd, dsm.crs,
                                 f"ODM ortho {source}")
            references.append((f"odm-pair {target[-4:]}<-{source[-4:]}", target, ortho,
                               partial(line_of_sight, projector(pose_s)),
                               "DJI frame vs the ortho of another frame of the flight on the DSM "
                               f"({how})"))
    # SOURCE.md, check 4: the frames' orthos on the DSM agree within 0.2 px of its 0.8 m grid
    return [RealCase(name, targets[target][0], targets[target][1], frames[target][1], local,
                     ortho, dsm, None, 2.0, 0.0, note, truth_m=0.16, reference_los=los,
                     nav=targets[target][2],
                     truth_camera=recon if calibration != "opensfm" else None,
                     camera_sigma=sigma.get(target) if stored else None)
            for name, target, ortho, los, note in references]


# the soft reference: a Gaussian of 0.5 m (a 1.2 m wide edge, six to ten of the frames'
# 0.12-0.2 m pixels: a national ortho against a UAV frame), a gamma of 0.7, a
# gain of 0.8 with a +-15 % sweep across the ortho, an offset of 20 and 2 grey levels of
# noise
SOFT_BLUR_M = 0.5


def soften_ortho(ortho, seed: int = 0):
    """``ortho`` (grey, nodata 0) as a reference of another sensor, several times softer
    than the frames: blurred by :data:`SOFT_BLUR_M`, another response curve (gamma 0.7,
    gain 0.8 swept by +-15 % across it, offset 20) and sensor noise (2 grey levels)."""
    from dataclasses import replace

    a = ortho.data.astype(np.float32)
    nodata = ~(a > 0)
    sigma_px = SOFT_BLUR_M / abs(ortho.transform.a)
    # over the valid pixels only: nodata blurred in would darken the mosaic's edges
    weight = cv2.GaussianBlur((~nodata).astype(np.float32), (0, 0), sigma_px)
    with np.errstate(invalid="ignore", divide="ignore"):
        a = cv2.GaussianBlur(np.where(nodata, 0.0, a).astype(np.float32), (0, 0), sigma_px) / weight
    a = np.nan_to_num(a)
    h, w = a.shape
    yy, xx = np.mgrid[0:h, 0:w]
    gain = 0.8 * (1 + 0.15 * np.sin(xx / w * 2.1 + 0.3) * np.cos(yy / h * 1.7))
    a = 255 * (np.clip(a, 0, 255) / 255) ** 0.7 * gain + 20
    a += np.random.default_rng(seed).normal(0.0, 2.0, a.shape)
    a = np.clip(np.round(a), 1, 255).astype(ortho.data.dtype)
    a[nodata] = 0
    return replace(ortho, data=a)


def write_odm_reference(target: str, path: Path, root: Path | None = None) -> dict:
    """The ``odm`` reference of frame ``target`` (``"0136"``) as a GeoTIFF a user would
    have: the mosaic ortho of the flight's other frames (grey, 0.25 m, nodata 0).

    Returns ``{"ortho", "dsm", "frame", "camera", "centre_crs"}``: the paths
    ``aerial-ldp`` is given (the frame as stored, OpenSfM's
    ``reconstruction.json`` as its camera file, the ODM DSM) and the frame's
    true camera centre in the DSM's CRS.
    """
    case = next(c for c in odm_cases(root) if c.name == f"odm {target}<-mosaic")
    write_reference(case.ortho, path)
    d = (root or real_root()) / _ODM
    return {"ortho": Path(path), "dsm": d / "odm_dem" / "dsm.tif",
            "frame": d / "images" / f"100_0005_{target}.tif",
            "camera": d / "opensfm" / "reconstruction.json",
            "centre_crs": case.frame.crs_from_enu(case.pose.center[None])[0]}
