"""Shared by the problem families of :mod:`pipelines.bench_honest`: a problem, one run, coverage.

Coverage of the 95 % interval is counted per axis (|error| <= 1.96 std for
X, Y, Z, heading, pitch, roll) and for the 3-D centre ellipsoid (chi-square
3 dof), with Wilson 95 % intervals of the counts.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.stats import chi2

from aerial_ldp.camera import Camera, Pose, heading_pitch_roll
from aerial_ldp.ld import locate
from pipelines.bench_calibration import wilson

AXES = ("X", "Y", "Z", "heading", "pitch", "roll")
Z95 = 1.959963984540054
Q95_3 = float(chi2.ppf(0.95, 3))
Q999_3 = float(chi2.ppf(0.999, 3))


@dataclass
class Problem:
    """One pose problem: correspondences, the sigma told to locate, the truth."""

    name: str
    points_world: np.ndarray
    pixels: np.ndarray
    sigma: np.ndarray | float | None
    camera: Camera
    pose_true: Pose
    is_good: np.ndarray
    true_sigma_px: np.ndarray | float
    # uncertainty of the truth itself (real data, complement truth): (6, 6) in
    # (X, Y, Z, theta) and (6,) standard deviations of X, Y, Z, heading, pitch, roll
    truth_cov: np.ndarray | None = None
    truth_std: np.ndarray | None = None


@dataclass
class Run:
    """One locate call on one problem."""

    problem: str
    seed: int
    ok: bool
    weak: bool
    center: np.ndarray | None
    error: np.ndarray | None      # (6,) estimate - truth: X, Y, Z (m), heading, pitch, roll (rad)
    std: np.ndarray | None        # (6,) reported
    d2_center: float
    consensus: int
    false_members: int
    good: int
    sigma0: float
    info: dict = field(default_factory=dict)


def _angle_diff(a, b):
    return np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b))))


def run_locate(p: Problem, seed: int, **kw) -> Run:
    """``locate`` on one problem (told ``p.sigma``), compared with the truth."""
    res = locate(p.points_world, p.pixels, p.camera, sigma=p.sigma, rng=seed, **kw)
    good = int(np.count_nonzero(p.is_good))
    weak = bool(getattr(res, "weak", False))
    info = {k: getattr(res, k) for k in ("variance_factor", "covariance_source") if hasattr(res, k)}
    if not res.ok:
        return Run(p.name, seed, False, weak, None, None, None, np.nan, 0, 0, good, np.nan,
                   {"reason": res.reason, **info})
    e = np.empty(6)
    e[:3] = res.center - p.pose_true.center
    e[3:] = _angle_diff(heading_pitch_roll(res.pose), heading_pitch_roll(p.pose_true))
    s = np.array([res.std[k] for k in AXES])
    cov_c = res.covariance[:3, :3]
    if p.truth_std is not None:  # the truth's own error, independent of the estimate's
        s = np.sqrt(s ** 2 + p.truth_std ** 2)
        cov_c = cov_c + p.truth_cov[:3, :3]
    ec = -e[:3]
    try:
        d2 = float(ec @ np.linalg.solve(cov_c, ec))
    except np.linalg.LinAlgError:
        d2 = np.inf
    return Run(p.name, seed, True, weak, res.center.copy(), e, s, d2, res.num_consensus,
               int(np.count_nonzero(res.consensus & ~p.is_good)), good, float(res.sigma0), info)


def coverage(runs: list[Run]) -> dict:
    """Per-axis 95 % coverage, ellipsoid coverage, success and false members."""
    got = [r for r in runs if r.ok]
    out = {"problems": len(runs), "poses": len(got)}
    if not got:
        return out
    E = np.array([r.error for r in got])
    S = np.array([r.std for r in got])
    inside = np.abs(E) <= Z95 * S
    out.update({f"cov_{a}": float(inside[:, i].mean()) for i, a in enumerate(AXES)})
    out.update({f"ci_{a}": wilson(int(inside[:, i].sum()), len(got)) for i, a in enumerate(AXES)})
    d2 = np.array([r.d2_center for r in got])
    out["cov_ellipsoid"] = float(np.mean(d2 <= Q95_3))
    out["ci_ellipsoid"] = wilson(int(np.sum(d2 <= Q95_3)), len(got))
    out["success"] = float(np.mean([np.linalg.norm(r.error[:3]) < 10 for r in got])) * len(got) / len(runs)
    # real data: a "false" member is > 1.5 px from the truth (it may be within its claimed sigma)
    out["with_false"] = float(np.mean([r.false_members > 0 for r in got]))
    out["median_sigma0"] = float(np.nanmedian([r.sigma0 for r in got]))
    out["weak"] = int(sum(r.weak for r in got))
    out["median_err_over_std"] = [float(v) for v in np.median(np.abs(E) / S, axis=0)]
    return out


def seed_spread(problems: list[Problem], seeds=range(10), **kw) -> list[dict]:
    """Per problem: seed-to-seed std of the centre vs the median reported std."""
    rows = []
    for p in problems:
        runs = [run_locate(p, s, **kw) for s in seeds]
        got = [r for r in runs if r.ok]
        if len(got) < 2:
            rows.append({"problem": p.name, "poses": len(got)})
            continue
        C = np.array([r.center for r in got])
        spread = C.std(axis=0, ddof=1)
        rep = np.median(np.array([r.std[:3] for r in got]), axis=0)
        sizes = sorted({r.consensus for r in got})
        rows.append({"problem": p.name, "poses": len(got), "spread": spread.tolist(),
                     "reported": rep.tolist(), "ratio": (spread / rep).tolist(),
                     "consensus_sizes": sizes,
                     "max_move_over_std": float(np.max(np.abs(C - C.mean(0)) / rep))})
    return rows


def pct(x) -> str:
    return "-" if x is None or not np.isfinite(x) else f"{100 * x:.0f}%"


def pct_ci(c: dict, key: str) -> str:
    """``96 (92-98)``: a coverage and its Wilson 95 % interval, percent."""
    lo, hi = c[f"ci_{key}"]
    return f"{100 * c[f'cov_{key}']:.0f} ({100 * lo:.0f}-{100 * hi:.0f})"


def coverage_table(groups: dict[str, dict]) -> str:
    """Coverage per axis and of the centre ellipsoid, % (Wilson 95 % interval)."""
    head = ("| problems | poses | X | Y | Z | heading | pitch | roll | centre ellipsoid "
            "| success (< 10 m) | with a false member | weak | median sigma0 |\n"
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n")
    body = []
    for name, c in groups.items():
        if not c.get("poses"):
            body.append(f"| {name} | 0 / {c['problems']} |" + " - |" * 11)
            continue
        body.append(f"| {name} | {c['poses']} / {c['problems']} | "
                    + " | ".join(pct_ci(c, a) for a in AXES)
                    + f" | {pct_ci(c, 'ellipsoid')} | {pct(c['success'])} "
                    f"| {pct(c['with_false'])} | {c['weak']} | {c['median_sigma0']:.2f} |")
    return head + "\n".join(body) + "\n"


def seeds_table(rows: list[dict]) -> str:
    head = ("| problem | poses | spread X / Y / Z (m) | reported std X / Y / Z (m) "
            "| spread / std | consensus sizes |\n|---|---:|---|---|---|---|\n")
    body = []
    for r in rows:
        if "spread" not in r:
            body.append(f"| {r['problem']} | {r['poses']} | - | - | - | - |")
            continue
        body.append(f"| {r['problem']} | {r['poses']} | "
                    + " / ".join(f"{v:.2f}" for v in r["spread"]) + " | "
                    + " / ".join(f"{v:.2f}" for v in r["reported"]) + " | "
                    + " / ".join(f"{v:.2f}" for v in r["ratio"])
                    + f" | {', '.join(map(str, r['consensus_sizes']))} |")
    ratios = np.array([r["ratio"] for r in rows if "ratio" in r])
    if len(ratios):
        body.append("| **largest over the problems** | | | | **"
                    + " / ".join(f"{v:.2f}" for v in ratios.max(axis=0)) + "** | |")
    return head + "\n".join(body) + "\n"
