"""The real frame/reference pairs of ``../shared/real/`` as matcher test cases.

Each case is a frame (grey array), its camera, its true pose in a local ENU
frame, a reference ortho (a :class:`~aerial_ldp.io.raster.Raster`) and
heights (DEM or a flat height), built from the data as each ``SOURCE.md``
describes:

* ``ngi-qb2``: an NGI 2015 aerial frame (RGB, known pose) against QuickBird-2
  2003 (panchromatic) orthorectified here with its bias-corrected RPC on the
  DEM: another date (12 years) and another sensor.
* ``ngi-ngi``: an NGI frame against the ortho of a frame of the other strip
  (same day, opposite heading).
* ``s2``: a crop of the 2016-05-29 Sentinel-2 scene modelled as a nadir frame
  20 km up, against the 2016-06-08 scene (10 days, clouds), with the measured
  misregistration between the dates as the truth.
* ``odm``, ``odm-pair``, ``odm-exif``: a DJI frame of a 2019 UAV flight against
  orthos of the flight's other frames on the ODM DSM (:mod:`pipelines.real_odm`).

The true pose in ENU is fitted (``cv2.solvePnP``) to the source's own
projection of a grid of DEM points, so it carries no convention of ours; the
fit's RMS is reported with the case. The data are read in place and never
copied (their licences: each ``SOURCE.md``).

References
----------
Fischler & Bolles (1981), Sec. IV.E (a real frame against reference imagery).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path

import numpy as np
import rasterio
import yaml
from affine import Affine
from pyproj import CRS, Proj, Transformer

from aerial_ldp.camera import Camera, IntrinsicsPrior, Pose
from aerial_ldp.frontend.predict import NavPrior
from aerial_ldp.geo.dem import sample_dem
from aerial_ldp.io.raster import Raster, read_raster, to_gray
from aerial_ldp.geo.frame import LocalFrame
from pipelines.real_geometry import fit_pose, line_of_sight, orthorectify

__all__ = ["RealCase", "real_root", "ngi_cases", "s2_cases", "all_cases"]


def real_root() -> Path:
    """``../shared/real`` beside the repository root, else ``/work/shared/real``."""
    here = Path(__file__).resolve().parents[1] / ".." / "shared" / "real"
    return here if here.is_dir() else Path(os.environ.get("AERIAL_LDP_REAL", "/work/shared/real"))


@dataclass
class RealCase:
    """One real frame against one reference.

    Attributes
    ----------
    name : str
    image : (H, W) array
        The grey frame.
    camera : Camera
    pose : Pose
        True ``cam_from_world`` in ``frame``'s ENU.
    frame : LocalFrame
    ortho : Raster
        The reference (grey).
    dem : Raster or None
        Heights, in the ortho's CRS (None: ``height``).
    height : float or None
    tolerance_px : float
        The matcher's part of the tolerance: a match within this of the truth
        is correct where the truth itself is exact (see :meth:`tolerance_at`).
    pose_fit_rms_px : float
        RMS of the ENU pose against the source's projection.
    note : str
    truth_m : float
        Accuracy on the ground of the truth of a landmark's position (the
        consistency of the frame's pose, the reference ortho and the height
        model as the pair's ``SOURCE.md`` measured it), metres; 0: exact.
    reference_los : callable or None
        (N, 3) ortho-CRS points -> (N, 3) their step along the line of sight
        of the image the reference ortho was made from, per metre of height
        (:func:`pipelines.real_geometry.line_of_sight`); None where the
        reference has no DEM-dependent view (Sentinel-2, synthetic).
    nav : NavPrior or None
        The frame's own navigation prior (its EXIF GPS and gimbal attitude);
        None: the benchmark draws priors around the truth.
    truth_camera : Camera or None
        The camera the truth is projected with, where the one the frame is
        matched and located with is not the true one (DJI's factory
        calibration against the flight's self-calibration); None: ``camera``.
    camera_sigma : IntrinsicsPrior or None
        How well ``camera`` is known, as ``aerial-ldp georef`` takes it from
        the camera file (:func:`aerial_ldp.io.camera_file.camera_sigma_of`);
        None: exact.
    """

    name: str
    image: np.ndarray
    camera: Camera
    pose: Pose
    frame: LocalFrame
    ortho: Raster
    dem: Raster | None
    height: float | None
    tolerance_px: float
    pose_fit_rms_px: float
    note: str = ""
    truth_m: float = 0.0
    reference_los: Callable[[np.ndarray], np.ndarray] | None = None
    nav: NavPrior | None = None
    truth_camera: Camera | None = None
    camera_sigma: IntrinsicsPrior | None = None

    def tolerance_at(self, points_enu: np.ndarray) -> np.ndarray:
        """(N,) px: the tolerance of a match of each landmark, the matcher's and the truth's.

        ``sqrt(tolerance_px^2 + (truth_m * s)^2)`` with ``s`` the largest
        singular value of the (2, 2) Jacobian of the true projection against
        horizontal ground metres at the landmark (frame pixels per metre):
        a match cannot be held closer to the truth than the truth is known.
        For a UAV frame of 7 cm pixels, a truth good to 0.16 m is 2.3 pixels;
        for a 5.6 m aerial frame, 1 m is 0.2 pixel.
        """
        X = np.asarray(points_enu, float)
        uv = self.camera.project(X, self.pose)
        cols = [(self.camera.project(X + step, self.pose) - uv) for step in np.eye(3)[:2]]
        J = np.stack(cols, axis=-1)  # (N, 2, 2): pixels per ground metre east, north
        s = np.linalg.svd(np.nan_to_num(J), compute_uv=False)[:, 0]
        return np.sqrt(self.tolerance_px ** 2 + (self.truth_m * s) ** 2)

    def epipolar_at(self, points_crs: np.ndarray, points_enu: np.ndarray) -> np.ndarray:
        """(N, 2) px: how far a landmark's true image moves per metre of DEM height error.

        The reference ortho shows a feature where its source image's ray meets
        the DEM; if the DEM is ``dh`` off there, the feature's true image in
        this frame is ``dh`` times this vector away from the truth computed
        on the DEM, along the epipolar line of the two views. NaN without
        :attr:`reference_los`.
        """
        if self.reference_los is None:
            return np.full((len(points_enu), 2), np.nan)
        d = self.reference_los(np.asarray(points_crs, float))
        moved = self.frame.enu_from_crs(np.asarray(points_crs, float) + d)
        return self.camera.project(moved, self.pose) - self.camera.project(points_enu, self.pose)


# ---------------------------------------------------------------- NGI + QuickBird

_NGI = "orthority_ngi_qb2"
NGI_FRAMES = ("3324c_2015_1004_05_0182_RGB", "3324c_2015_1004_05_0184_RGB",
              "3324c_2015_1004_06_0251_RGB", "3324c_2015_1004_06_0253_RGB")
# geoid height over the site (SOURCE.md: median of GCP h - DEM), EGM2008 -> ellipsoid
_GEOID_N = 27.5


def _rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def _rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _ngi_projector(C, opk_deg, camera: Camera):
    """SOURCE.md's NGI model: R_patb = Rx(o) Ry(p) Rz(k), R_cv = R_patb diag(1, -1, -1)."""
    o, p, k = np.radians(opk_deg)
    R_cv = _rot_x(o) @ _rot_y(p) @ _rot_z(k) @ np.diag([1.0, -1.0, -1.0])

    def project(X):
        xc = (np.asarray(X, float) - C) @ R_cv  # = R_cv^T (X - C), row-wise
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = camera.focal_px * xc[:, :2] / xc[:, 2:3] + camera.principal_point
        uv[xc[:, 2] <= 0] = np.nan
        return uv
    return project


def _rpc_projector(rpc: dict, bias=(0.0, 0.0)):
    """RPC00B: (N, 3) lon, lat, ellipsoidal h -> (N, 2) (col, row), 0 = centre of the first pixel."""
    def terms(L, P, H):
        one = np.ones_like(L)
        return np.stack([one, L, P, H, L * P, L * H, P * H, L * L, P * P, H * H, P * L * H,
                         L**3, L * P * P, L * H * H, L * L * P, P**3, P * H * H, L * L * H,
                         P * P * H, H**3])

    def project(llh):
        llh = np.asarray(llh, float)
        L = (llh[:, 0] - rpc["long_off"]) / rpc["long_scale"]
        P = (llh[:, 1] - rpc["lat_off"]) / rpc["lat_scale"]
        H = (llh[:, 2] - rpc["height_off"]) / rpc["height_scale"]
        T = terms(L, P, H)
        line = (np.asarray(rpc["line_num_coeff"]) @ T) / (np.asarray(rpc["line_den_coeff"]) @ T)
        samp = (np.asarray(rpc["samp_num_coeff"]) @ T) / (np.asarray(rpc["samp_den_coeff"]) @ T)
        return np.column_stack([samp * rpc["samp_scale"] + rpc["samp_off"] - bias[0],
                                line * rpc["line_scale"] + rpc["line_off"] - bias[1]])
    return project


def _qb2_ortho(root: Path, dem: Raster, crs: CRS, bounds) -> tuple[Raster, Callable, dict]:
    """QuickBird-2 (2003) orthorectified with the GCP-bias-corrected RPC on the DEM (5 m):
    the ortho, its projection (CRS -> QuickBird pixels) and the GCP check."""
    import json

    d = root / _NGI / "rpc"
    rpc = yaml.safe_load((d / "rpc_param.yaml").read_text())["qb2_basic1b.tif"]["rpc"]
    with rasterio.open(d / "qb2_basic1b.tif") as ds:
        qb = ds.read(1)
    gcps = json.loads((d / "gcps.geojson").read_text())["features"]
    ji = np.array([g["properties"]["ji"] for g in gcps])
    llh = np.array([g["geometry"]["coordinates"] for g in gcps])
    inside = (ji[:, 0] >= 0) & (ji[:, 1] >= 0) & (ji[:, 0] < qb.shape[1]) & (ji[:, 1] < qb.shape[0])
    pred = _rpc_projector(rpc)(llh)
    bias = np.mean(pred[inside] - ji[inside], axis=0)
    rms = float(np.sqrt(np.mean(np.sum((pred[inside] - bias - ji[inside]) ** 2, axis=1))))
    project_rpc = _rpc_projector(rpc, bias)
    to_ll = Transformer.from_crs(crs, "EPSG:4326", always_xy=True)

    def project(X):
        lon, lat = to_ll.transform(X[:, 0], X[:, 1])
        # RPC columns/rows have 0 at the first pixel's centre: + 0.5 for package pixels
        return project_rpc(np.column_stack([lon, lat, X[:, 2] + _GEOID_N])) + 0.5

    ortho = orthorectify(qb, project, dem, None, bounds, 5.0, crs, "QuickBird-2 2003 RPC ortho")
    return ortho, project, {"gcp_bias_px": bias.round(2).tolist(), "gcp_rms_after_px": round(rms, 3),
                   "gcps_used": int(inside.sum())}


def ngi_cases(root: Path | None = None, *, qb2: bool = True, across: bool = True
              ) -> list[RealCase]:
    """NGI frames against the QuickBird ortho (``qb2``), and against the other
    strip's orthos (``across``)."""
    root = root or real_root()
    d = root / _NGI / "ngi"
    with rasterio.open(d / f"{NGI_FRAMES[0]}.tif") as ds:
        crs = CRS.from_user_input(ds.crs.to_wkt())
    dem = read_raster(d / "dem.tif", what="DEM")
    # the DEM's compound CRS names EGM2008 heights; the poses use the same heights,
    # so the horizontal CRS is the one to solve in (no geoid grid needed)
    dem = replace(dem, crs=crs)
    camera = Camera(640, 1152, 120.0 / 165.888 * 1152)
    eo = {}
    for line in (d / "camera_pos_ori.txt").read_text().split("\n"):
        parts = line.split()
        if len(parts) == 7:
            eo[parts[0]] = (np.array(parts[1:4], float), np.array(parts[4:7], float))
    frames = {}
    xb, yb = [], []
    for name in NGI_FRAMES:
        with rasterio.open(d / f"{name}.tif") as ds:
            img = to_gray(ds.read())
        C, opk = eo[name]
        proj = _ngi_projector(C, opk, camera)
        frames[name] = (img, proj, C)
    # one local frame for all: the middle of the four centres, at the DEM's median height
    cs = np.array([frames[n][2] for n in NGI_FRAMES])
    origin = np.r_[cs[:, :2].mean(axis=0), float(np.nanmedian(dem.data))]
    local = LocalFrame(crs.to_wkt(), origin)
    gx, gy = np.meshgrid(np.linspace(-5000, 5000, 41), np.linspace(-7000, 7000, 57))
    cases = []
    poses = {}
    for name in NGI_FRAMES:
        img, proj, C = frames[name]
        g = np.column_stack([C[0] + gx.ravel(), C[1] + gy.ravel()])
        z = sample_dem(dem, g[:, 0], g[:, 1])
        ok = np.isfinite(z)
        pose, rms = fit_pose(proj, np.column_stack([g[ok], z[ok]]), local, camera)
        poses[name] = (pose, rms)
        xb.append(C[0])
        yb.append(C[1])
    x0, y0, x1, y1 = dem.bounds()
    qb_bounds = (max(x0, min(xb) - 3000), max(y0, min(yb) - 4500), min(x1, max(xb) + 3000),
                 min(y1, max(yb) + 4500))
    qb, qb_project, info = _qb2_ortho(root, dem, crs, qb_bounds) if qb2 else (None, None, {})
    for name in NGI_FRAMES if qb2 else ():
        img, proj, C = frames[name]
        pose, rms = poses[name]
        # SOURCE.md, check 3: the QuickBird and NGI orthos agree within 1 m
        cases.append(RealCase(f"ngi-qb2 {name[-8:-4]}", img, camera, pose, local, qb, dem, None,
                              2.0, rms, f"QuickBird 2003 pan vs NGI 2015 RGB; RPC {info}",
                              truth_m=1.0, reference_los=partial(line_of_sight, qb_project)))
    # across strips: each strip-05 frame against the ortho of the strip-06 frame that
    # overlaps it most, and the reverse
    pairs = [(NGI_FRAMES[0], NGI_FRAMES[3]), (NGI_FRAMES[1], NGI_FRAMES[2]),
             (NGI_FRAMES[3], NGI_FRAMES[0]), (NGI_FRAMES[2], NGI_FRAMES[1])]
    for target, source in pairs if across else ():
        img_s, proj_s, C_s = frames[source]
        b = (C_s[0] - 1800, C_s[1] - 3200, C_s[0] + 1800, C_s[1] + 3200)
        ortho = orthorectify(img_s, proj_s, dem, None, b, 5.0, crs, f"NGI ortho {source}")
        img, proj, C = frames[target]
        pose, rms = poses[target]
        cases.append(RealCase(f"ngi-ngi {target[-8:-4]}<-{source[-8:-4]}", img, camera, pose,
                              local, ortho, dem, None, 2.0, rms,
                              "NGI 2015 frame vs the other strip's ortho (same day)",
                              truth_m=0.8,  # SOURCE.md, check 1: within 0.8 m
                              reference_los=partial(line_of_sight, proj_s)))
    return cases


def write_reference(ortho: Raster, path: Path) -> None:
    """A case's reference ortho as a single-band GeoTIFF (nodata 0), as a user has one."""
    with rasterio.open(path, "w", driver="GTiff", width=ortho.data.shape[1],
                       height=ortho.data.shape[0], count=1, dtype=ortho.data.dtype,
                       crs=ortho.crs, transform=ortho.transform, nodata=0) as ds:
        ds.write(ortho.data, 1)


def write_ngi_reference(target: str, path: Path, root: Path | None = None) -> dict:
    """The ``ngi-qb2`` reference of NGI frame ``target`` (``"0182"``) as a GeoTIFF a user
    would have: the QuickBird-2 image of 2003 orthorectified by its RPCs on the NGI DEM
    (grey, 5 m, nodata 0).

    Returns ``{"ortho", "dem", "frame", "camera", "nav", "centre_crs"}``: the paths
    ``aerial-ldp`` is given (the DEM, the frame, Orthority's interior parameters and
    exterior-parameter CSV with its ``.prj``, all read in place) and the frame's true
    camera centre in the ortho's CRS.
    """
    case = next(c for c in ngi_cases(root, across=False) if c.name == f"ngi-qb2 {target}")
    write_reference(case.ortho, path)
    d = (root or real_root()) / _NGI
    frame = next(n for n in NGI_FRAMES if f"_{target}_" in n)
    return {"ortho": Path(path), "dem": d / "ngi" / "dem.tif",
            "frame": d / "ngi" / f"{frame}.tif", "camera": d / "io" / "ngi_int_param.yaml",
            "nav": d / "io" / "ngi_xyz_opk.csv",
            "centre_crs": case.frame.crs_from_enu(case.pose.center[None])[0]}


# ---------------------------------------------------------------- Sentinel-2

_S2 = "sentinel2_t33uuu"
# target against reference (SOURCE.md): +0.67 px east, -1.89 px in rows (north), the
# cloudy window -2.05; a feature at reference grid (c, r) is at target grid (c + dx, r + dy)
S2_SHIFT_PX = {"clear": (0.67, -1.89), "cloudy": (0.72, -2.05)}
S2_WINDOWS = {"clear": (340000.0, 5849240.0), "cloudy": (343000.0, 5859240.0)}


def s2_cases(root: Path | None = None, size_px: int = 1024) -> list[RealCase]:
    """Crops of the 2016-05-29 scene as nadir frames against the 2016-06-08 scene."""
    root = root or real_root()
    d = root / _S2
    ref = read_raster(d / "ref_S2A_20160608T153121_T33UUU_sub.jp2", what="ortho")
    ref = replace(ref, nodata=0)
    with rasterio.open(d / "tgt_S2A_20160529T153631_T33UUU_sub.jp2") as ds:
        tgt = ds.read(1)
        tgt_tf = ds.transform
    crs = ref.crs
    height = 40.0  # L1C is orthorectified: a flat height keeps both grids consistent
    cases = []
    for key, (e0, n0) in S2_WINDOWS.items():
        col0 = int(round((e0 - tgt_tf.c) / tgt_tf.a))
        row0 = int(round((n0 - tgt_tf.f) / tgt_tf.e))
        img = tgt[row0:row0 + size_px, col0:col0 + size_px].astype(np.float32)
        dx, dy = S2_SHIFT_PX[key]
        gsd = 10.0
        ec, nc = e0 + size_px * gsd / 2, n0 - size_px * gsd / 2
        local = LocalFrame(crs.to_wkt(), np.array([ec, nc, height]))
        H = 20000.0
        lon, lat = Transformer.from_crs(crs, "EPSG:4326", always_xy=True).transform(ec, nc)
        k = Proj(crs).get_factors(lon, lat).meridional_scale
        camera = Camera(size_px, size_px, H * k / gsd)

        def project(X, e0=e0, n0=n0, dx=dx, dy=dy):
            return np.column_stack([(X[:, 0] - e0) / gsd + dx, (n0 - X[:, 1]) / gsd + dy])

        gx, gy = np.meshgrid(np.linspace(0, size_px * gsd, 21), np.linspace(0, size_px * gsd, 21))
        g = np.column_stack([e0 + gx.ravel(), n0 - gy.ravel(), np.full(gx.size, height)])
        # a nadir pinhole 20 km up that images the UTM grid: fitted to the grid mapping
        # (the centre starts above the crop centre; solvePnP refines it)
        pose, rms = fit_pose(project, g, local, camera)
        # the reference: the other date around the crop (2 km margin for the search)
        c0 = int((e0 - 2000 - ref.transform.c) / 10)
        r0 = int((ref.transform.f - (n0 + 2000)) / 10)
        c0, r0 = max(c0, 0), max(r0, 0)
        span = size_px + 400
        sub = ref.data[r0:r0 + span, c0:c0 + span]
        tf = ref.transform @ Affine.translation(c0, r0)
        ortho = Raster(sub, tf, crs, ref.path, 0)
        cases.append(RealCase(f"s2 {key}", img, camera, pose, local, ortho, None, height, 1.5, rms,
                              "Sentinel-2 2016-05-29 crop vs 2016-06-08 (10 days"
                              + (", clouds)" if key == "cloudy" else ")")))
    return cases


def all_cases(root: Path | None = None) -> list[RealCase]:
    return ngi_cases(root) + s2_cases(root)


# ---------------------------------------------------------------- synthetic "another date"

def synthetic_cases(seeds=(0, 1), *, changed: bool = True) -> list[RealCase]:
    """``data_synth.make_two_dates`` frames: low-altitude views (1024 x 768, 250 m up,
    0.5 m pixels, 10 deg tilt) of date B against the soft date-A reference.

    ``changed=False`` uses ``DateChange.none()`` (the same-date control).
    The cases carry ``permanent`` (bool per landmark) once a database is built:
    see :func:`data_synth.another_date.permanent_landmarks`.
    """
    from aerial_ldp.camera import rotation_from_heading_pitch_roll
    from data_synth.another_date import DateChange, make_two_dates
    from data_synth.render import render_frame

    cases = []
    camera = Camera(1024, 768, 500.0)
    for seed in seeds:
        two = make_two_dates(size_m=(700.0, 700.0), seed=seed,
                             change=DateChange() if changed else DateChange.none())
        rng = np.random.default_rng(seed)
        ref = two.reference
        ground = float(np.nanmedian(ref.dem))
        hpr = np.radians([rng.uniform(0, 360), rng.normal(0, 10), rng.normal(0, 10)])
        c = np.r_[rng.normal(0, 15, 2), ground - ref.frame.origin[2] + 250.0]
        pose = Pose.from_center(rotation_from_heading_pitch_roll(hpr), c)
        image = to_gray(render_frame(two.other, camera, pose))
        crs = CRS.from_user_input(ref.crs)
        ortho = Raster(to_gray(ref.ortho), ref.ortho_transform, crs, f"two-dates seed {seed} A")
        dem = Raster(ref.dem, ref.dem_transform, crs, f"two-dates seed {seed} DEM")
        case = RealCase(f"synth-{'date' if changed else 'same'} {seed}", image, camera, pose,
                        ref.frame, ortho, dem, None, 2.0, 0.0,
                        "data_synth.make_two_dates " + ("(another date)" if changed else "(no change)"))
        case.two_dates = two
        cases.append(case)
    return cases
