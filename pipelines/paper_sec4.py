"""The paper's RANSAC/LD experiments: Sec. IV.C (pruning fails, RANSAC does not) and Table I.

Scenario of both (the Sec. IV.E camera and flight): f = 2000 px, 2000 x 2000 px,
4,000 ft (1219.2 m) above terrain of +-30 m relief, 1 px noise on good
correspondences (``data_synth.ldp.make_ldp``).

Sec. IV.C: 20 landmarks, 5 gross errors "further than 10 pixels from their
actual locations". Gross errors spread uniformly over the image (hundreds of
px) are deleted by the pruning heuristic every time; the errors that fool
least squares are the moderate ones a correlator makes, so here the 5 gross
errors are 10-20 px off, in one image neighbourhood and roughly one
direction (a mis-registered patch). Seeds are searched, as the paper did,
for a problem on which the heuristic keeps a gross error while RANSAC/LD's
final consensus is exactly the 15 good correspondences.

Table I (Sec. IV.D): 50 problems of 30 correspondences, each good with
probability w (binomial, 25 problems at w = 0.8 and 25 at w = 0.6), half
nadir and half oblique (30 deg), gross errors uniform in the image and
>= 10 px from the truth; RANSAC/LD in paper mode with the iterative P3P of
A.3 when the solvers provide it.

Run: ``python -m pipelines.paper_sec4 sec4c`` / ``table1`` (or the CLI
``aerial-ldp paper sec4c`` / ``table1``).

References
----------
Fischler & Bolles (1981), Sec. IV.C, IV.D, Table I.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from aerial_ldp.baselines import PruneResult, lsq_prune_pose
from aerial_ldp.camera import Pose
from aerial_ldp.ld import LDResult, locate

__all__ = [
    "PAPER_TABLE1",
    "Sec4cOutcome",
    "sec4c_problem",
    "run_sec4c",
    "format_sec4c",
    "Table1Row",
    "run_table1",
    "format_table1",
]

# Table I of the paper: (good correspondences, final consensus, triples, camera positions).
PAPER_TABLE1 = {
    0.8: [(22, 19, 6, 10), (23, 23, 1, 3), (19, 19, 2, 3), (25, 25, 1, 2), (24, 23, 3, 8)],
    0.6: [(21, 20, 11, 21), (17, 17, 1, 1), (17, 16, 6, 8), (18, 16, 9, 21), (21, 18, 9, 15)],
}


def _problem(n_points, seed, **kw):
    from data_synth.ldp import make_ldp

    return make_ldp(n_points, rng=seed, **kw)


def sec4c_problem(seed: int, n_points: int = 20, n_gross: int = 5, gross_px=(10.0, 20.0)):
    """One Sec. IV.C problem: (problem, pixels, is_inlier, navigation prior).

    The navigation prior (truth moved by ~20 m and ~1 deg) starts the pruning
    heuristic's first least-squares fit: on this near-planar scene the DLT of
    contaminated data is too poor a start (documented in docs/ld.md).
    """
    p = _problem(n_points, seed, n_inliers=n_points)
    rr = np.random.default_rng([seed, 4])
    centre = rr.uniform(0, [p.camera.width, p.camera.height])
    bad = np.argsort(np.linalg.norm(p.pixels_true - centre, axis=1))[:n_gross]
    angle = rr.uniform(0, 2 * np.pi) + rr.normal(0, 0.2, n_gross)
    radius = rr.uniform(*gross_px, n_gross)
    uv = p.pixels.copy()
    uv[bad] = p.pixels_true[bad] + radius[:, None] * np.column_stack([np.cos(angle), np.sin(angle)])
    inlier = np.ones(n_points, bool)
    inlier[bad] = False
    R = Rotation.from_rotvec(rr.normal(0, 0.02, 3)).as_matrix() @ p.pose_true.R
    prior = Pose.from_center(R, p.pose_true.center + rr.normal(0, 20, 3))
    return p, uv, inlier, prior


@dataclass
class Sec4cOutcome:
    seed: int
    seeds_tried: int
    inlier: np.ndarray
    prune: PruneResult
    ld: LDResult
    center_true: np.ndarray
    found: bool

    @property
    def prune_gross_kept(self) -> int:
        return int(np.count_nonzero(self.prune.kept & ~self.inlier))

    @property
    def ld_exact(self) -> bool:
        return bool(self.ld.ok and np.array_equal(self.ld.consensus, self.inlier))


def run_sec4c(seed: int = 0, max_seeds: int = 200, options: str = "paper") -> Sec4cOutcome:
    """Search seeds from ``seed`` for the Sec. IV.C situation; the first hit (or the last tried)."""
    out = None
    for k in range(max_seeds):
        s = seed + k
        p, uv, inlier, prior = sec4c_problem(s)
        prune = lsq_prune_pose(p.points_world, uv, p.camera, sigma=1.0, pose0=prior)
        ld = locate(p.points_world, uv, p.camera, rng=s, options=options,
                    outlier_prob=1 - inlier.mean())
        out = Sec4cOutcome(s, k + 1, inlier, prune, ld, p.pose_true.center, False)
        if out.prune_gross_kept > 0 and out.ld_exact:
            out.found = True
            return out
    return out


def format_sec4c(o: Sec4cOutcome) -> str:
    n = len(o.inlier)
    lines = [
        "Sec. IV.C: a location determination problem on which least-squares pruning fails",
        f"  {n} landmarks, {int((~o.inlier).sum())} gross errors (10-20 px off), 1 px noise; "
        f"seed {o.seed} (searched {o.seeds_tried} seed(s))",
        "",
        "  Least-squares pruning heuristic (delete the largest deviation, refit, stop at <= 3 sigma):",
        f"    deleted {len(o.prune.deleted)} correspondence(s), of which "
        f"{int((~o.inlier[o.prune.deleted]).sum()) if o.prune.deleted else 0} gross",
        f"    returned a model on {int(o.prune.kept.sum())} correspondences, "
        f"{o.prune_gross_kept} of them gross errors",
    ]
    if o.prune.pose is not None:
        lines.append(f"    centre error {np.linalg.norm(o.prune.pose.center - o.center_true):.2f} m")
    lines += ["", "  RANSAC/LD (paper mode):"]
    if o.ld.ok:
        lines += [
            f"    triples considered {o.ld.triples_considered}, camera positions considered "
            f"{o.ld.positions_considered}",
            f"    consensus: first {o.ld.first_consensus}, after each least-squares fit "
            f"{o.ld.consensus_history}",
            f"    final consensus {o.ld.num_consensus}: {int((o.ld.consensus & o.inlier).sum())} good, "
            f"{int((o.ld.consensus & ~o.inlier).sum())} gross; exactly the good ones: {o.ld_exact}",
            f"    centre error {np.linalg.norm(o.ld.center - o.center_true):.2f} m",
        ]
    else:
        lines.append(f"    failed: {o.ld.reason}")
    lines += ["", "  Paper: the heuristic deleted two gross errors, then returned a model on 18",
              "  correspondences, three of them gross; RANSAC found the correct solution on the",
              "  second triple, its final consensus all the good correspondences and no gross error.",
              f"  Reproduced: {o.found}"]
    return "\n".join(lines)


@dataclass
class Table1Row:
    w: float
    view: str
    seed: int
    good: int
    final: int
    gross_in_final: int
    triples: int
    positions: int
    ok: bool
    center_error: float
    history: list = field(default_factory=list)


def _iterative_available() -> bool:
    from aerial_ldp import solvers

    return any(hasattr(solvers, n) for n in ("p3p_iterative_batch", "p3p_iterative"))


def run_table1(problems: int = 50, seed: int = 0, n_points: int = 30,
               options: str = "paper", p3p: str | None = None) -> list[Table1Row]:
    """Table I: ``problems`` LDPs, half at w = 0.8, half at w = 0.6, alternating nadir/oblique."""
    if p3p is None:
        p3p = "iterative" if (options == "paper" and _iterative_available()) else "closed"
    rows = []
    for i in range(problems):
        w = 0.8 if i < (problems + 1) // 2 else 0.6
        view = "nadir" if i % 2 == 0 else "oblique"
        s = seed + i
        p = _problem(n_points, s, outlier_ratio=1 - w, binomial=True, view=view)
        r = locate(p.points_world, p.pixels, p.camera, rng=s, options=options,
                   outlier_prob=1 - w, p3p=p3p)
        err = float(np.linalg.norm(r.center - p.pose_true.center)) if r.ok else float("inf")
        rows.append(Table1Row(w, view, s, p.n_inliers, r.num_consensus,
                              int(np.count_nonzero(r.consensus & ~p.is_inlier)),
                              r.triples_considered, r.positions_considered, r.ok, err,
                              list(r.consensus_history)))
    return rows


def format_table1(rows: list[Table1Row], typical: int = 5, p3p: str = "") -> str:
    lines = [
        "Table I (Sec. IV.D): RANSAC/LD on synthetic LDPs, 30 correspondences, 1 px noise,",
        f"gross errors >= 10 px; {len(rows)} problems{(', P3P ' + p3p) if p3p else ''}",
        "",
        "  ours: good  final  triples  positions  gross-in-final  view      | paper: good  final  triples  positions",
    ]
    for w in (0.8, 0.6):
        sub = [r for r in rows if r.w == w][:typical]
        lines.append(f"  w = {w}")
        for j, r in enumerate(sub):
            paper = PAPER_TABLE1[w][j] if j < len(PAPER_TABLE1[w]) else None
            ptxt = "" if paper is None else "{:>11}{:>7}{:>9}{:>11}".format(*paper)
            lines.append(f"  {r.good:>10}{r.final:>7}{r.triples:>9}{r.positions:>11}"
                         f"{r.gross_in_final:>16}  {r.view:<8}  |{ptxt}")
    n_gross = sum(r.gross_in_final > 0 for r in rows)
    n_fail = sum(not r.ok for r in rows)
    med = np.median([r.center_error for r in rows if r.ok]) if any(r.ok for r in rows) else float("nan")
    lines += [
        "",
        f"  all {len(rows)} problems: {n_gross} with a gross error in the final consensus, "
        f"{n_fail} failed (ok=False); median centre error {med:.2f} m",
        f"  means: triples {np.mean([r.triples for r in rows]):.1f}, camera positions "
        f"{np.mean([r.positions for r in rows]):.1f}, final/good "
        f"{np.mean([r.final / max(r.good, 1) for r in rows]):.3f}",
        f"  claim 'no gross error in any final consensus set': {'holds' if n_gross == 0 else 'FAILS'}",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    which = argv[0] if argv else "table1"
    if which == "sec4c":
        print(format_sec4c(run_sec4c()))
    elif which == "calibration":
        trials = int(argv[1]) if len(argv) > 1 else 200
        for N, ratio in ((25, 0.2), (100, 0.5), (1000, 0.8)):
            print(calibration(trials, N, ratio))
            print(calibration(trials, N, ratio, sigma=1.0))
    elif which == "oracle":
        for row in oracle_ratio():
            print(row)
    elif which == "weak":
        trials = int(argv[1]) if len(argv) > 1 else 30
        print(format_weak(weak_geometry(trials)))
    elif which == "options":
        trials = int(argv[1]) if len(argv) > 1 else 10
        print(format_compare(compare_options(trials)))
    else:
        problems = int(argv[1]) if len(argv) > 1 else 50
        p3p = "iterative" if _iterative_available() else "closed"
        print(format_table1(run_table1(problems, p3p=p3p), p3p=p3p))
    return 0



# ---------------------------------------------------------------------------
# Paper mode vs the beyond-paper options (docs/ld.md, docs/benchmarks.md)
# ---------------------------------------------------------------------------
VARIANTS = {
    "paper": dict(options="paper"),
    "paper+adaptive": dict(options="paper", stopping="adaptive", accept_consensus=None),
    "paper+exact": dict(options="paper", stopping="hypergeometric", accept_consensus=None),
    "paper+msac": dict(options="paper", scoring="msac", accept_consensus=None,
                       stopping="hypergeometric"),
    "paper+LO": dict(options="paper", local_optimization=True, accept_consensus=None,
                     stopping="hypergeometric"),
    "default": dict(options="default"),
    "default+prosac": dict(options="default", sampler="prosac"),
    "paper+cap": dict(options="paper", max_model_px=15.0),
    "default-cap": dict(options="default", max_model_px=None),
}


def compare_options(trials: int = 10, sizes=(30, 100), ratios=(0.2, 0.5, 0.8), seed: int = 0):
    """Success rate, wrong poses, centre error and time of each variant, same problems.

    PROSAC gets an informative synthetic match score (good matches score
    higher on average, with overlap). Returns rows of dicts.
    """
    import time

    rows = []
    for N in sizes:
        for ratio in ratios:
            problems = [_problem(N, seed + i, outlier_ratio=ratio,
                                 view="nadir" if i % 2 == 0 else "oblique") for i in range(trials)]
            for name, kw in VARIANTS.items():
                ok = wrong = 0
                errs, times, triples = [], [], []
                for i, p in enumerate(problems):
                    q = p.is_inlier * 0.5 + np.random.default_rng(i).uniform(0, 1, N)
                    t0 = time.perf_counter()
                    r = locate(p.points_world, p.pixels, p.camera, rng=i, outlier_prob=ratio,
                               scores=q, **kw)
                    times.append(time.perf_counter() - t0)
                    triples.append(r.triples_considered)
                    if r.ok:
                        e = float(np.linalg.norm(r.center - p.pose_true.center))
                        ok += e < 10
                        wrong += e >= 10
                        errs.append(e)
                rows.append(dict(N=N, outlier_ratio=ratio, variant=name, success=ok / trials,
                                 wrong=wrong, median_error=float(np.median(errs)) if errs else np.nan,
                                 median_time=float(np.median(times)),
                                 mean_triples=float(np.mean(triples))))
    return rows


def format_compare(rows) -> str:
    lines = ["| N | outliers | variant | success | wrong poses | median centre err (m) | "
             "median time (s) | mean triples |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['N']} | {r['outlier_ratio']:.1f} | {r['variant']} | {r['success']:.2f} | "
                     f"{r['wrong']} | {r['median_error']:.2f} | {r['median_time']:.3f} | "
                     f"{r['mean_triples']:.1f} |")
    return "\n".join(lines)



def calibration(trials: int = 200, N: int = 100, outlier_ratio: float = 0.5, seed: int = 0,
                options: str = "default", **kw) -> dict:
    """Coverage of the reported 95 % ellipsoids of the centre and of the attitude.

    Each trial is a fresh problem (nadir and oblique alternating); the error
    ``(C_hat - C, log(R_hat R^T))`` is tested against the reported covariance
    blocks with the chi-square(3) 95 % quantile.
    """
    from scipy.stats import chi2

    q = chi2.ppf(0.95, 3)
    inside_c = inside_a = n = 0
    for i in range(trials):
        p = _problem(N, seed + i, outlier_ratio=outlier_ratio,
                     view="nadir" if i % 2 == 0 else "oblique")
        r = locate(p.points_world, p.pixels, p.camera, rng=i, outlier_prob=outlier_ratio,
                   options=options, **kw)
        if not r.ok:
            continue
        n += 1
        e_c = r.center - p.pose_true.center
        e_a = Rotation.from_matrix(r.pose.R @ p.pose_true.R.T).as_rotvec()
        inside_c += e_c @ np.linalg.solve(r.covariance[:3, :3], e_c) <= q
        inside_a += e_a @ np.linalg.solve(r.covariance[3:, 3:], e_a) <= q
    return {"trials": trials, "ok": n, "centre_coverage": inside_c / max(n, 1),
            "attitude_coverage": inside_a / max(n, 1), "N": N, "outlier_ratio": outlier_ratio}



def oracle_ratio(trials: int = 20, N: int = 1000, outlier_ratio: float = 0.2, seed: int = 0,
                 extension_confidence=(None, 0.999, 0.9999)) -> list[dict]:
    """Median centre error / oracle's for several extension-test sizes (docs/ld.md).

    The oracle is the least-squares resection on the true inliers started
    from the truth. ``None`` means the step (4) ellipse (G = 0.99).
    """
    from aerial_ldp.solvers.resection import resection

    out = []
    for ec in extension_confidence:
        ratios, kept = [], []
        for i in range(trials):
            p = _problem(N, seed + i, outlier_ratio=outlier_ratio,
                         view="nadir" if i % 2 == 0 else "oblique")
            r = locate(p.points_world, p.pixels, p.camera, rng=i, extension_confidence=ec)
            o = resection(p.pixels[p.is_inlier], p.points_world[p.is_inlier], p.camera,
                          p.pose_true)
            ratios.append(np.linalg.norm(r.center - p.pose_true.center)
                          / np.linalg.norm(o.pose.center - p.pose_true.center))
            kept.append((r.consensus & p.is_inlier).sum() / p.n_inliers)
        out.append({"extension_confidence": ec, "median_ratio": float(np.median(ratios)),
                    "inliers_kept": float(np.mean(kept)), "trials": trials, "N": N,
                    "outlier_ratio": outlier_ratio})
    return out




def weak_geometry(trials: int = 30, N: int = 30, ratio: float = 0.8):
    """The poses > 10 m off in ``compare_options``' 6-good-of-30 cell, examined.

    For each ``locate`` result at its defaults that is ok but >= 10 m from the
    true centre: is its consensus exactly the good correspondences (no gross
    error), what centre std it reported, and the squared Mahalanobis distance
    of its error under its own 3x3 centre covariance.
    """
    rows = []
    for i in range(trials):
        p = _problem(N, i, outlier_ratio=ratio, view="nadir" if i % 2 == 0 else "oblique")
        r = locate(p.points_world, p.pixels, p.camera, rng=i, outlier_prob=ratio)
        if not r.ok:
            continue
        e = r.center - p.pose_true.center
        if np.linalg.norm(e) < 10:
            continue
        C = r.covariance[:3, :3]
        rows.append(dict(problem=i, good=int(p.is_inlier.sum()), consensus=int(r.consensus.sum()),
                         gross_in_consensus=int((r.consensus & ~p.is_inlier).sum()),
                         exact=bool(np.array_equal(r.consensus, p.is_inlier)),
                         error_m=float(np.linalg.norm(e)), std_m=np.sqrt(np.diag(C)).tolist(),
                         mahalanobis2=float(e @ np.linalg.solve(C, e))))
    return rows


def format_weak(rows) -> str:
    from scipy.stats import chi2

    lines = ["| problem | good | consensus | gross in consensus | consensus = the good ones | "
             "centre error (m) | reported std X, Y, Z (m) | Mahalanobis^2 (95 %: "
             f"{chi2.ppf(0.95, 3):.1f}) |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        std = ", ".join(f"{v:.1f}" for v in r["std_m"])
        lines.append(f"| {r['problem']} | {r['good']} | {r['consensus']} | {r['gross_in_consensus']} | "
                     f"{'yes' if r['exact'] else 'no'} | {r['error_m']:.1f} | {std} | "
                     f"{r['mahalanobis2']:.1f} |")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
