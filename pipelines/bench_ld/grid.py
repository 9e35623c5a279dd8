"""The benchmark grid's problems and runs: every solver on the same synthetic LDPs.

One :class:`Record` per solver and problem; the problems of a cell come from
:func:`problem_rng`, so a cell's trials do not depend on the grid's shape.
``summary`` turns the records into rows and targets, ``tables`` into
markdown and figures.

References
----------
Fischler & Bolles (1981), Sec. IV.A (RANSAC/LD), IV.D (synthetic LDPs).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np

from aerial_ldp.compare import (DEFAULT_THRESHOLD_PX, PEERS, PeerResult, estimate_pose, oracle,
                                 rotation_error_vector)
from data_synth.ldp import make_ldp

VIEWS = ("nadir", "oblique")
SIZES = (25, 100, 1000)
OUTLIER_RATIOS = (0.2, 0.5, 0.8)
SUCCESS_M = 10.0
# chi-square, 3 dof, 99.9 %: a wrong pose whose covariance holds the truth is not silent
Q999_3 = 16.266236196238129
PEER_NAMES = ("pycolmap", "poselib", "opencv_ap3p", "opencv_magsac")
VIEW_VIEW = {"nadir": "nadir", "oblique": "oblique 30 deg"}
ERROR_PREFIX = "raised "


@dataclass
class Record:
    """One solver on one problem."""

    view: str
    n: int
    outlier_ratio: float
    trial: int
    solver: str
    ok: bool
    center_err_m: float  # nan without a pose
    rot_err_rad: float
    time_s: float
    n_inliers_true: int
    n_consensus: int
    false_inliers: int
    reason: str
    # squared Mahalanobis distances of the truth under the reported covariance
    d2_center: float = float("nan")
    d2_attitude: float = float("nan")
    case: str = "grid"  # or "edge" (5 good among 25)


def available_solvers() -> list[str]:
    """aerial_ldp first if ``locate`` imports, then the peers."""
    names = []
    try:
        from aerial_ldp.ld import locate  # noqa: F401

        names.append("aerial_ldp")
    except ImportError:
        pass
    return names + [n for n in PEER_NAMES if n in PEERS]


def parse_solver(name: str) -> tuple[str, dict]:
    """``'aerial_ldp[ellipse_confidence=0.999]'`` -> ``('aerial_ldp', {...: 0.999})``.

    A bracketed suffix names a ``locate`` variant (LDOptions overrides); values
    are parsed as numbers where they can be.
    """
    if "[" not in name:
        return name, {}
    base, rest = name.split("[", 1)
    kwargs = {}
    for item in rest.rstrip("]").split(","):
        key, value = item.split("=", 1)
        try:
            kwargs[key.strip()] = int(value) if value.strip().isdigit() else float(value)
        except ValueError:
            kwargs[key.strip()] = value.strip()
    return base, kwargs


def solver_order(name: str) -> tuple[int, str]:
    """Sort key of a solver's rows: aerial_ldp (and its variants), the peers, the oracle."""
    base = parse_solver(name)[0]
    ranks = {n: i for i, n in enumerate(["aerial_ldp", *PEER_NAMES, "oracle"])}
    return ranks.get(base, 99), name


def problem_rng(seed: int, view: str, n: int, ratio: float, trial: int) -> np.random.Generator:
    """A generator per problem: a cell's trials do not depend on the grid's shape."""
    return np.random.default_rng([seed, VIEWS.index(view), n, int(round(ratio * 100)), trial])


def _mahalanobis(cov: np.ndarray | None, pose_est, pose_true) -> tuple[float, float]:
    if cov is None or pose_est is None or not np.all(np.isfinite(cov)):
        return float("nan"), float("nan")
    e_c = pose_true.center - pose_est.center
    e_r = rotation_error_vector(pose_est, pose_true)
    try:
        d2c = float(e_c @ np.linalg.solve(cov[:3, :3], e_c))
        d2r = float(e_r @ np.linalg.solve(cov[3:, 3:], e_r))
    except np.linalg.LinAlgError:
        return float("nan"), float("nan")
    return d2c, d2r


def run_problem(problem, solvers, *, view, n, ratio, trial, threshold_px, confidence,
                max_iterations, locate_kwargs=None) -> list[Record]:
    """The oracle and every solver on one problem."""
    recs = []
    truth = problem.pose_true
    for name in ["oracle", *solvers]:
        if name == "oracle":
            res = oracle(problem.points_world, problem.pixels, problem.camera,
                         problem.is_inlier, truth, sigma_px=problem.sigma_px)
        else:
            base, kw = parse_solver(name)
            if base == "aerial_ldp":
                kw = {**(locate_kwargs or {}), **kw}
            t0 = time.perf_counter()
            try:
                res = estimate_pose(base, problem.points_world, problem.pixels, problem.camera,
                                    threshold_px=threshold_px, confidence=confidence,
                                    max_iterations=max_iterations, seed=trial, **kw)
            except Exception as exc:  # a crash is a result too: counted, not fatal
                res = PeerResult.failure(base, problem.n_points,
                                         f"{ERROR_PREFIX}{type(exc).__name__}: {exc}",
                                         time.perf_counter() - t0)
        has_pose = bool(res.ok) and res.pose is not None
        c_err = float(np.linalg.norm(res.pose.center - truth.center)) if has_pose else np.nan
        r_err = float(res.pose.rotation_angle_to(truth)) if has_pose else np.nan
        d2c, d2r = _mahalanobis(res.covariance, res.pose, truth) if has_pose else (np.nan,) * 2
        recs.append(Record(view, n, ratio, trial, name, has_pose, c_err, r_err, res.time_s,
                           problem.n_inliers, int(res.inliers.sum()),
                           int((res.inliers & ~problem.is_inlier).sum()), res.reason,
                           d2c, d2r))
    return recs


def run_grid(trials: int, *, solvers=None, views=VIEWS, sizes=SIZES, ratios=OUTLIER_RATIOS,
             threshold_px=DEFAULT_THRESHOLD_PX, confidence=0.99, max_iterations=10000,
             seed=2026, locate_kwargs=None, progress=True) -> list[Record]:
    solvers = available_solvers() if solvers is None else list(solvers)
    records: list[Record] = []
    for view in views:
        for n in sizes:
            for ratio in ratios:
                t0 = time.perf_counter()
                for trial in range(trials):
                    p = make_ldp(n, ratio, view=view, rng=problem_rng(seed, view, n, ratio, trial))
                    records += run_problem(p, solvers, view=view, n=n, ratio=ratio, trial=trial,
                                           threshold_px=threshold_px, confidence=confidence,
                                           max_iterations=max_iterations,
                                           locate_kwargs=locate_kwargs)
                if progress:
                    print(f"  cell {view:8s} N={n:5d} outliers={ratio:.1f}: "
                          f"{time.perf_counter() - t0:6.1f} s", file=sys.stderr, flush=True)
    return records


def run_edge(trials: int, *, solvers=None, views=VIEWS, threshold_px=DEFAULT_THRESHOLD_PX,
             confidence=0.99, max_iterations=10000, seed=2026,
             locate_kwargs=None) -> list[Record]:
    """5 good correspondences among 25: too few for a trustworthy resection."""
    solvers = available_solvers() if solvers is None else list(solvers)
    records: list[Record] = []
    for view in views:
        for trial in range(trials):
            rng = np.random.default_rng([seed, 99, VIEWS.index(view), trial])
            p = make_ldp(25, view=view, n_inliers=5, rng=rng)
            recs = run_problem(p, solvers, view=view, n=25, ratio=0.8, trial=trial,
                               threshold_px=threshold_px, confidence=confidence,
                               max_iterations=max_iterations, locate_kwargs=locate_kwargs)
            for r in recs:
                r.case = "edge"
            records += recs
    return records
