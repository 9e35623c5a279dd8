"""P3P on noisy all-good triples of the aerial scenario: is the true pose among the solutions?

    python -m pipelines.bench_p3p_noisy [--problems 100] [--triples 200] [--seed 0] [--markdown]

The Sec. IV.E scenario (``data_synth.ldp.make_ldp``: f = 2000 px,
2000 x 2000 px, 1219.2 m above terrain of +-30 m relief, 1 px noise), nadir
and 30 deg oblique. Each problem has 30 good correspondences (no gross
errors); ``--triples`` random triples of distinct points are drawn from
each. A triple "gives the truth" at a tolerance (d, theta) when one of the
poses a solver returns has its centre within d and its rotation within
theta of the true pose; three tolerances are reported, (5 m, 0.1 deg),
(50 m, 1 deg) and (250 m, 5 deg): a minimal sample with 1 px noise is far
less accurate than the full solve (median centre error ~20 m), and the
triples near the danger cylinder much less. With noise the exact system A1-A3 of a
triple may have no real solution near the truth (two roots of A18 merge
into a complex pair: a nadir view of a near-flat scene is close to the
danger cylinder of many triples); the closed form then needs the near-real
candidates of ``solvers.p3p_batch(..., near_real=True)``. The last three
columns are about those triples (the root of A18 nearest the true
x = b / a is a complex pair): their share, the median over them of the
best centre error, and, as the reference for what the data support, the
median centre error of a least-squares fit of their six image coordinates
started at the truth (the first 200 such triples).

Solvers on the same triples, one process: ``p3p_batch`` with and without
the near-real candidates, ``poselib.p3p`` (one call per triple). The same
triples with exact pixels are the control (every solver should give the
truth there).

    python -m pipelines.bench_p3p_noisy --exact-random 100000

compares ``near_real`` off and on on ``pipelines.bench_p3p``'s random exact
instances (accuracy of the true pose, extra solutions, time).

    python -m pipelines.bench_p3p_noisy --ld [--table1-problems 500] [--options-trials 30]

runs RANSAC/LD (``pipelines.paper_sec4``: Table I with the closed-form P3P,
and the options comparison) twice on the same problems, with
``solvers.p3p_batch`` at ``near_real=False`` and at ``near_real=True``.
``locate`` picks its P3P by name (``p3p="closed"`` -> ``solvers.p3p_batch``),
so for this comparison the package attribute is swapped for the duration of
each run and restored after.

References
----------
Fischler & Bolles (1981), App. A (P3P), Sec. IV.A step (2) (every all-good
triple is assumed to give the true position), Sec. IV.E (the scenario).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

__all__ = ["format_rows", "main", "reprojection_fit_error", "run", "run_exact_random", "run_ld",
           "triples", "true_root_complex"]


def triples(problems: int = 100, per_problem: int = 200, seed: int = 0, view: str = "nadir",
            n_points: int = 30, noise_px: float = 1.0):
    """All-good triples of ``problems`` LDPs.

    Returns ``bearings (K,3,3)`` from the noisy pixels, ``bearings_exact
    (K,3,3)`` from the true pixels, ``points_world (K,3,3)``, ``R (K,3,3)``,
    ``center (K,3)`` of the true pose, K = problems * per_problem.
    """
    from data_synth.ldp import make_ldp

    out = {k: [] for k in ("f", "f0", "X", "R", "C")}
    for i in range(problems):
        p = make_ldp(n_points, 0.0, view=view, noise_px=noise_px, rng=[seed, i])
        rng = np.random.default_rng([seed, i, 1])
        idx = np.argsort(rng.random((per_problem, n_points)), axis=1)[:, :3]
        out["f"].append(p.camera.bearings(p.pixels)[idx])
        out["f0"].append(p.camera.bearings(p.pixels_true)[idx])
        out["X"].append(p.points_world[idx])
        out["R"].append(np.broadcast_to(p.pose_true.R, (per_problem, 3, 3)))
        out["C"].append(np.broadcast_to(p.pose_true.center, (per_problem, 3)))
    return tuple(np.concatenate(out[k]) for k in ("f", "f0", "X", "R", "C"))


# (centre m, rotation deg) tolerances for "gives the truth"
TOLERANCES = ((5.0, 0.1), (50.0, 1.0), (250.0, 5.0))
# Triples (per view) of the least-squares reference on the complex-root triples.
REFERENCE_TRIPLES = 200


def _hits(R, t, idx, R_true, C_true, centre_m, angle_deg):
    """(K,) bool: some pose of triple k is within the centre and angle tolerances."""
    K = len(R_true)
    hit = np.zeros(K, dtype=bool)
    if len(idx) == 0:
        return hit
    C = -np.einsum("nji,nj->ni", R, t)
    dc = np.linalg.norm(C - C_true[idx], axis=1)
    cos = (np.einsum("nij,nij->n", R, R_true[idx]) - 1.0) * 0.5
    ang = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    good = (dc <= centre_m) & (ang <= angle_deg)     # False for NaN poses
    hit[idx[good]] = True
    return hit


def _best_centre_error(R, t, idx, C_true):
    best = np.full(len(C_true), np.inf)
    if len(idx):
        dc = np.linalg.norm(-np.einsum("nji,nj->ni", R, t) - C_true[idx], axis=1)
        dc[~np.isfinite(dc)] = np.inf
        np.minimum.at(best, idx, dc)
    return best


def true_root_complex(f, X, C_true, imag_tol: float = 1e-5) -> np.ndarray:
    """(K,) bool: the root of A18 nearest the true x = b / a is a complex pair
    (imaginary part above ``imag_tol`` relative): the noisy exact system has
    no real solution near the truth."""
    from aerial_ldp.solvers.p3p_core import quartic_from_K
    from aerial_ldp.solvers.quartic import a18_roots

    legs = np.linalg.norm(X - C_true[:, None, :], axis=2)
    x_true = legs[:, 1] / legs[:, 0]
    u = f / np.linalg.norm(f, axis=2, keepdims=True)
    cos = [np.einsum("ki,ki->k", u[:, i], u[:, j]) for i, j in ((0, 1), (0, 2), (1, 2))]
    d2 = [np.sum((X[:, i] - X[:, j]) ** 2, axis=1) for i, j in ((0, 1), (0, 2), (1, 2))]
    re, im = a18_roots(np.stack(quartic_from_K(d2[2] / d2[1], d2[2] / d2[0], *cos), axis=1))
    j = np.argmin(np.abs(re - x_true[:, None]) + im, axis=1)
    k = np.arange(len(f))
    return im[k, j] > imag_tol * np.abs(re[k, j])


def reprojection_fit_error(f, X, R_true, C_true, focal_px: float = 2000.0) -> np.ndarray:
    """(K,) centre error of the least-squares fit of the six image coordinates
    of each triple, started at the truth (scipy): the pose the noisy data
    support best, whether or not an exact solution exists."""
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    out = np.empty(len(f))
    for k in range(len(f)):  # reference only, a few hundred triples
        uv = f[k, :, :2] / f[k, :, 2:]

        def res(p, k=k, uv=uv):
            R = Rotation.from_rotvec(p[:3]).as_matrix() @ R_true[k]
            v = (X[k] - C_true[k] - p[3:]) @ R.T
            return ((v[:, :2] / v[:, 2:]) - uv).ravel() * focal_px

        fit = least_squares(res, np.zeros(6), x_scale=np.array([1e-3] * 3 + [1.0] * 3))
        out[k] = np.linalg.norm(fit.x[3:])
    return out


def _ours(f, X, near_real):
    from aerial_ldp import solvers

    t0 = time.process_time()
    out = solvers.p3p_batch(f, X, near_real=near_real)
    return out.R, out.t, out.triple_index, time.process_time() - t0


def _poselib(f, X):
    import poselib

    t0 = time.process_time()
    sols = [poselib.p3p(f[k], X[k]) for k in range(len(f))]
    dt = time.process_time() - t0
    R = np.array([p.R for s in sols for p in s]).reshape(-1, 3, 3)
    t = np.array([p.t for s in sols for p in s]).reshape(-1, 3)
    idx = np.array([k for k, s in enumerate(sols) for _ in s], dtype=int)
    return R, t, idx, dt


def run(problems: int = 100, per_problem: int = 200, seed: int = 0,
        tolerances=TOLERANCES, views=("nadir", "oblique")) -> list[dict]:
    """Fraction of triples giving the truth, per view, data (noisy / exact) and solver."""
    import poselib

    rows = []
    for view in views:
        f, f0, X, R_true, C_true = triples(problems, per_problem, seed, view)
        fold = true_root_complex(f, X, C_true)
        ref = np.flatnonzero(fold)[:REFERENCE_TRIPLES]
        fold_ref = float(np.median(reprojection_fit_error(f[ref], X[ref], R_true[ref], C_true[ref])))
        for data, bearings in (("1 px noise", f), ("exact", f0)):
            solvers = (("aerial_ldp p3p_batch, near_real=False", lambda b, X=X: _ours(b, X, False)),
                       ("aerial_ldp p3p_batch, near_real=True", lambda b, X=X: _ours(b, X, True)),
                       (f"poselib.p3p {poselib.__version__}", lambda b, X=X: _poselib(b, X)))
            for name, fn in solvers:
                R, t, idx, cpu = fn(bearings)
                hits = [float(_hits(R, t, idx, R_true, C_true, d, a).mean()) for d, a in tolerances]
                best = _best_centre_error(R, t, idx, C_true)
                on_fold = data != "exact" and fold.any()
                rows.append({"view": view, "data": data, "solver": name, "triples": len(f),
                             "gives_truth": dict(zip(tolerances, hits)),
                             "median_best_centre_error": float(np.median(best)),
                             "true_root_complex": float(fold.mean()) if on_fold else float("nan"),
                             "fold_median_best_centre_error":
                                 float(np.median(best[fold])) if on_fold else float("nan"),
                             "fold_reference": fold_ref if on_fold else float("nan"),
                             "no_solution": float(np.mean(np.bincount(idx, minlength=len(f)) == 0)),
                             "solutions_per_triple": len(idx) / len(f),
                             "us_per_triple_cpu": cpu / len(f) * 1e6})
    return rows


def format_rows(rows, markdown: bool = False) -> str:
    tols = list(rows[0]["gives_truth"]) if rows else []
    head = (["view", "data", "solver", "triples"]
            + [f"truth within {d:g} m, {a:g} deg" for d, a in tols]
            + ["median best centre err (m)", "no solution", "sols/triple", "us/triple CPU",
               "true root complex", "median best centre err there (m)",
               "6-coordinate fit there (m)"])
    lines = []
    if markdown:
        lines += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = ([r["view"], r["data"], r["solver"], f"{r['triples']}"]
                 + [f"{v:.4f}" for v in r["gives_truth"].values()]
                 + [f"{r['median_best_centre_error']:.3g}", f"{r['no_solution']:.4f}",
                    f"{r['solutions_per_triple']:.3f}", f"{r['us_per_triple_cpu']:.2f}"]
                 + ([f"{r['true_root_complex']:.4f}", f"{r['fold_median_best_centre_error']:.3g}",
                     f"{r['fold_reference']:.3g}"] if np.isfinite(r["true_root_complex"])
                    else ["", "", ""]))
        lines.append("| " + " | ".join(cells) + " |" if markdown else "  ".join(cells))
    return "\n".join(lines)


def run_exact_random(n: int = 100_000, seed: int = 0) -> str:
    """``pipelines.bench_p3p``'s random exact instances with ``near_real`` off and on."""
    from aerial_ldp import solvers
    from pipelines.bench_p3p import _min_error, instances

    f, X, R_true, t_true = instances(n, seed)
    lines = [f"{n} random exact instances of pipelines.bench_p3p (seed {seed}):", "",
             ("| near_real | found (<1e-6) | median error | p99 error | max error (found) | "
              "sols/instance | us/triple CPU (best of 3) |"), "|---|---|---|---|---|---|---|"]
    for flag in (False, True):
        cpu = []
        for _ in range(3):
            t0 = time.process_time()
            out = solvers.p3p_batch(f, X, near_real=flag)
            cpu.append(time.process_time() - t0)
        best = _min_error(out.R, out.t, out.triple_index, R_true, t_true, n)
        found = best[best < 1e-6]
        lines.append(f"| {flag} | {np.mean(best < 1e-6):.6f} | {np.median(best):.2e} | "
                     f"{np.percentile(best, 99):.2e} | {found.max():.1e} | "
                     f"{len(out.triple_index) / n:.4f} | {min(cpu) / n * 1e6:.3f} |")
    return "\n".join(lines)


class _NearReal:
    """Context: ``aerial_ldp.solvers.p3p_batch`` called with ``near_real=flag``."""

    def __init__(self, flag: bool):
        self.flag = flag

    def __enter__(self):
        import functools

        from aerial_ldp import solvers
        from aerial_ldp.solvers.p3p import p3p_batch

        self._saved = solvers.p3p_batch
        solvers.p3p_batch = functools.partial(p3p_batch, near_real=self.flag)

    def __exit__(self, *exc):
        from aerial_ldp import solvers

        solvers.p3p_batch = self._saved


def run_ld(table1_problems: int = 500, options_trials: int = 30, seed: int = 0) -> str:
    """RANSAC/LD with and without the near-real candidates (Table I, options), as text."""
    from pipelines import paper_sec4 as ps

    lines = [f"Table I, closed-form P3P, paper mode, {table1_problems} problems (seed {seed}):", "",
             ("| near_real | failed (ok=False) | gross error in final | centre err > 10 m | "
              "median centre err (m) | mean triples | mean positions | final/good | time (s) |"),
             "|---|---|---|---|---|---|---|---|---|"]
    for flag in (False, True):
        with _NearReal(flag):
            t0 = time.perf_counter()
            rows = ps.run_table1(table1_problems, seed=seed, p3p="closed")
            dt = time.perf_counter() - t0
        ok = [r for r in rows if r.ok]
        lines.append(
            f"| {flag} | {sum(not r.ok for r in rows)} | {sum(r.gross_in_final > 0 for r in rows)} | "
            f"{sum(r.center_error > 10 for r in ok)} | "
            f"{np.median([r.center_error for r in ok]):.2f} | {np.mean([r.triples for r in rows]):.2f} | "
            f"{np.mean([r.positions for r in rows]):.2f} | "
            f"{np.mean([r.final / max(r.good, 1) for r in rows]):.3f} | {dt:.1f} |")
    if options_trials:
        res = {}
        for flag in (False, True):
            with _NearReal(flag):
                res[flag] = ps.compare_options(options_trials, seed=seed)
        lines += ["", (f"Options comparison ({options_trials} problems per cell; success = ok and "
                       "< 10 m; near_real False -> True):"), "",
                  "| N | outliers | variant | success | wrong poses | mean triples | median time (s) |",
                  "|---|---|---|---|---|---|---|"]
        for a, b in zip(res[False], res[True]):
            lines.append(f"| {a['N']} | {a['outlier_ratio']:.1f} | {a['variant']} | "
                         f"{a['success']:.2f} -> {b['success']:.2f} | {a['wrong']} -> {b['wrong']} | "
                         f"{a['mean_triples']:.1f} -> {b['mean_triples']:.1f} | "
                         f"{a['median_time']:.3f} -> {b['median_time']:.3f} |")
    return "\n".join(lines)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--problems", type=int, default=100)
    parser.add_argument("--triples", type=int, default=200, help="triples per problem")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--markdown", action="store_true")
    parser.add_argument("--ld", action="store_true",
                        help="RANSAC/LD with and without the near-real candidates instead")
    parser.add_argument("--table1-problems", type=int, default=500)
    parser.add_argument("--options-trials", type=int, default=30, help="0 to skip")
    parser.add_argument("--exact-random", type=int, default=0, metavar="N",
                        help="instead: N random exact instances of pipelines.bench_p3p, "
                             "near_real off and on")
    args = parser.parse_args(argv)
    if args.exact_random:
        print(run_exact_random(args.exact_random, args.seed))
        return
    if args.ld:
        print(run_ld(args.table1_problems, args.options_trials, args.seed))
        return
    rows = run(args.problems, args.triples, args.seed)
    print(format_rows(rows, args.markdown))


if __name__ == "__main__":
    main()
