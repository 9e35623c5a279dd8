"""P3P accuracy and throughput: aerial_ldp against PoseLib and OpenCV, one run.

    python -m pipelines.bench_p3p [--n 100000] [--seed 0] [--markdown]
                                  [--calls 1,8,128,6144] [--compile]

Random instances (uniform random rotation, camera centre ~ N(0, 2^2) per
axis, three points at depths 1-10 inside a 90 deg field of view), the same
for every solver. For each instance the error of a solver is the smallest
``||R - R_true||_F + ||t - t_true||`` over the poses it returns (inf if it
returns none); "found" is the fraction with error < 1e-6.

Solvers: ``solvers.p3p_batch`` (App. A closed form, the compiled kernel, all
instances in one call), ``solvers.p3p_iterative_batch`` (A.3), ``poselib.p3p`` (one Python
call per instance; PoseLib's P3P, Persson & Nordberg's Lambda Twist),
``cv2.solveP3P`` with SOLVEPNP_P3P (Ding et al. 2023) and SOLVEPNP_AP3P
(Ke & Roumeliotis 2017), normalised image coordinates with K = I.
Times: CPU (process) time, and wall time, per triple: the batch's best of
three calls, one pass of the Python loops. The ratios use CPU time (the
machine is shared; wall time includes waiting for a core).

Per-call cost (``--calls``): ``p3p_batch`` on batches of K triples (the
sizes RANSAC/LD calls with) against K calls of ``poselib.p3p``. (The kernel's
agreement with its numpy reference is a test: tests/solvers/test_p3p_numba.py.)
Compile time (``--compile``): two fresh processes on an empty numba cache
directory: the first compiles the kernel and writes the cache, the second
loads it.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["instances", "run", "per_call", "compile_time", "main"]


def instances(n: int, rng=0):
    """``bearings (n,3,3)``, ``points_world (n,3,3)``, ``R (n,3,3)``, ``t (n,3)``."""
    rng = np.random.default_rng(rng)
    R = Rotation.random(n, random_state=rng).as_matrix()
    center = rng.normal(scale=2.0, size=(n, 3))
    t = -np.einsum("nij,nj->ni", R, center)
    uv = rng.uniform(-1.0, 1.0, size=(n, 3, 2))         # tan(45 deg) = 1
    depth = rng.uniform(1.0, 10.0, size=(n, 3))
    x_cam = np.concatenate([uv, np.ones((n, 3, 1))], axis=2) * depth[..., None]
    bearings = x_cam / np.linalg.norm(x_cam, axis=2, keepdims=True)
    X = np.einsum("nji,nkj->nki", R, x_cam - t[:, None, :])
    return bearings, X, R, t


class _Clock:
    """CPU (process) and wall time of a block; CPU is what the ratios use, as
    the machine is shared and wall time includes waiting for a core."""

    def __enter__(self):
        self._cpu, self._wall = time.process_time(), time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.cpu = time.process_time() - self._cpu
        self.wall = time.perf_counter() - self._wall

    def per(self, n):
        return self.cpu / n, self.wall / n


def _min_error(R, t, idx, R_true, t_true, n):
    best = np.full(n, np.inf)
    if len(idx):
        err = (np.linalg.norm(R - R_true[idx], axis=(1, 2))
               + np.linalg.norm(t - t_true[idx], axis=1))
        err[~np.isfinite(err)] = np.inf
        np.minimum.at(best, idx, err)
    return best


def _ours(f, X, iterative=False):
    from aerial_ldp import solvers

    if iterative:
        fn = solvers.p3p_iterative_batch
    else:
        fn = solvers.p3p_batch
        fn(f[:1], X[:1])            # numba: load the kernel before the clock starts
    times = []
    for _ in range(1 if iterative else 3):
        with _Clock() as clock:
            out = fn(f, X)
        times.append(clock)
    best = min(times, key=lambda c: c.cpu)
    return out.R, out.t, out.triple_index, best.per(len(f))


def _poselib(f, X):
    """PoseLib, one call per triple; times of the bare calls and of the calls
    plus reading R, t out (what a caller needs)."""
    import poselib

    with _Clock() as bare:
        out = [poselib.p3p(f[k], X[k]) for k in range(len(f))]
    with _Clock() as read:
        out = [[(p.R, p.t) for p in sols] for sols in out]
    Rs = [R for sols in out for R, _ in sols]
    ts = [t for sols in out for _, t in sols]
    idx = [k for k, sols in enumerate(out) for _ in sols]
    call = bare.per(len(f))
    with_read = tuple(c + r for c, r in zip(call, read.per(len(f)), strict=True))
    return (np.array(Rs).reshape(-1, 3, 3), np.array(ts).reshape(-1, 3),
            np.array(idx, int), call, with_read)


def _opencv(f, X, flag):
    import cv2

    K = np.eye(3)
    img = np.ascontiguousarray(f[..., :2] / f[..., 2:])
    Xc = np.ascontiguousarray(X)
    with _Clock() as clock:
        out = [cv2.solveP3P(Xc[k], img[k], K, None, flags=flag) for k in range(len(f))]
    per_call = clock.per(len(f))
    Rs, ts, idx = [], [], []
    for k, (_, rvecs, tvecs) in enumerate(out):
        for r, t in zip(rvecs, tvecs, strict=True):
            Rs.append(cv2.Rodrigues(r)[0])
            ts.append(np.ravel(t))
            idx.append(k)
    return (np.array(Rs).reshape(-1, 3, 3), np.array(ts).reshape(-1, 3),
            np.array(idx, int), per_call)


def run(n: int = 100_000, seed: int = 0, iterative_n: int | None = 20_000) -> list[dict]:
    """Accuracy and time of every solver on the same ``n`` instances."""
    import cv2

    f, X, R_true, t_true = instances(n, seed)
    rows = []

    def add(name, R, t, idx, per, n_used=n, note=""):
        best = _min_error(R, t, idx, R_true[:n_used], t_true[:n_used], n_used)
        found = best[best < 1e-6]
        rows.append({
            "solver": name, "instances": n_used,
            "found": float(np.mean(best < 1e-6)),
            "median": float(np.median(best)),
            "p99": float(np.percentile(best, 99)),
            "max_found": float(found.max()) if len(found) else float("nan"),
            "solutions_per_instance": len(idx) / n_used,
            "us_per_triple_cpu": per[0] * 1e6, "us_per_triple_wall": per[1] * 1e6,
            "note": note,
        })

    add("aerial_ldp p3p_batch (App. A)", *_ours(f, X), note="one call, all triples")
    if iterative_n:
        m = min(iterative_n, n)
        add("aerial_ldp p3p_iterative_batch (A.3)", *_ours(f[:m], X[:m], iterative=True),
            n_used=m, note="one call")
    R, t, idx, call, with_read = _poselib(f, X)
    add("poselib.p3p 2.0.5", R, t, idx, call, note="one Python call per triple (call only)")
    add("poselib.p3p 2.0.5, + R, t read out", R, t, idx, with_read,
        note="the same calls plus reading each pose's R, t")
    add("cv2.solveP3P SOLVEPNP_P3P", *_opencv(f, X, cv2.SOLVEPNP_P3P),
        note=f"OpenCV {cv2.__version__}, one call per triple")
    add("cv2.solveP3P SOLVEPNP_AP3P", *_opencv(f, X, cv2.SOLVEPNP_AP3P),
        note=f"OpenCV {cv2.__version__}, one call per triple")
    return rows


def format_rows(rows, markdown: bool = False) -> str:
    head = ["solver", "instances", "found (<1e-6)", "median error", "p99 error",
            "max error (found)", "sols/instance", "us/triple CPU", "us/triple wall", "note"]
    lines = []
    if markdown:
        lines.append("| " + " | ".join(head) + " |")
        lines.append("|" + "---|" * len(head))
    else:
        lines.append("  ".join(f"{h:>14}" for h in head[:-1]))
    for r in rows:
        cells = [r["solver"], f"{r['instances']}", f"{r['found']:.6f}", f"{r['median']:.2e}",
                 f"{r['p99']:.2e}", f"{r['max_found']:.1e}", f"{r['solutions_per_instance']:.3f}",
                 f"{r['us_per_triple_cpu']:.3f}", f"{r['us_per_triple_wall']:.3f}", r["note"]]
        lines.append("| " + " | ".join(cells) + " |" if markdown
                     else "  ".join(f"{c:>14}" for c in cells[:-1]) + "  " + cells[-1])
    lines.append("")
    ours = [r for r in rows if r["solver"].startswith("aerial_ldp p3p_batch")]
    for r in rows:
        if r["solver"].startswith("poselib"):
            for o in ours:
                ratios = [r[f"us_per_triple_{k}"] / o[f"us_per_triple_{k}"] for k in ("cpu", "wall")]
                lines.append(f"{r['solver']} per call / p3p_batch per triple: "
                             f"{ratios[0]:.1f}x (CPU), {ratios[1]:.1f}x (wall)")
    return "\n".join(lines)


def _cpu_per_call(fn, min_seconds=0.3, min_calls=3):
    """CPU seconds per call of ``fn()``, over at least ``min_seconds``."""
    fn()
    calls, start = 0, time.process_time()
    while True:
        fn()
        calls += 1
        spent = time.process_time() - start
        if calls >= min_calls and spent >= min_seconds:
            return spent / calls


def per_call(sizes=(1, 8, 128, 6144), seed: int = 0) -> list[dict]:
    """CPU cost of one ``p3p_batch`` call on K triples and of the
    K ``poselib.p3p`` calls that solve the same triples."""
    import poselib

    from aerial_ldp import solvers

    f, X, _, _ = instances(max(sizes), seed)
    rows = []
    for K in sizes:
        fk, Xk = f[:K], X[:K]
        pl = _cpu_per_call(lambda fk=fk, Xk=Xk: [poselib.p3p(fk[k], Xk[k]) for k in range(len(fk))])
        us = _cpu_per_call(lambda fk=fk, Xk=Xk: solvers.p3p_batch(fk, Xk))
        rows.append({"K": K, "us_per_call": us * 1e6,
                     "us_per_triple": us * 1e6 / K, "poselib_us": pl * 1e6,
                     "poselib_over_ours": pl / us})
    return rows


def format_per_call(rows, markdown: bool = False) -> str:
    head = ["K triples", "us/call CPU", "us/triple CPU",
            "poselib.p3p x K, us CPU", "poselib / p3p_batch"]
    cells = [[f"{r['K']}", f"{r['us_per_call']:.1f}", f"{r['us_per_triple']:.3f}",
              f"{r['poselib_us']:.1f}", f"{r['poselib_over_ours']:.1f}x"] for r in rows]
    if markdown:
        return "\n".join(["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
                         + ["| " + " | ".join(c) + " |" for c in cells])
    return "\n".join("  ".join(f"{c:>12}" for c in line) for line in [head] + cells)


_COMPILE_SNIPPET = """
import time
t0 = time.perf_counter()
from aerial_ldp.solvers import p3p_kernels
t1 = time.perf_counter()
p3p_kernels.warm_up()
print(t1 - t0, time.perf_counter() - t1)
"""


def compile_time() -> dict:
    """Seconds to import the kernel module and to make its first calls, in a
    fresh process on an empty numba cache (compiles) and again (loads it)."""
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for key in ("cold", "cached"):
            res = subprocess.run([sys.executable, "-c", _COMPILE_SNIPPET], env=env, check=True,
                                 capture_output=True, text=True)
            imp, first = map(float, res.stdout.split())
            out[key] = {"import_s": imp, "first_calls_s": first}
    return out


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=100_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--iterative-n", type=int, default=20_000,
                        help="instances for the (slower) A.3 solver; 0 to skip")
    parser.add_argument("--markdown", action="store_true")
    parser.add_argument("--calls", default="1,8,128,6144",
                        help="batch sizes K for the per-call costs; empty to skip")
    parser.add_argument("--compile", action="store_true",
                        help="also time the kernel's cold compile and its cache load")
    args = parser.parse_args(argv)
    rows = run(args.n, args.seed, args.iterative_n)
    print(format_rows(rows, args.markdown))
    if args.calls:
        print()
        print(format_per_call(per_call(tuple(int(k) for k in args.calls.split(",")), args.seed),
                              args.markdown))
    if args.compile:
        ct = compile_time()
        print()
        for key, v in ct.items():
            print(f"numba kernel, {key} cache: import {v['import_s']:.2f} s, "
                  f"first calls (warm_up) {v['first_calls_s']:.2f} s")


if __name__ == "__main__":
    main()
