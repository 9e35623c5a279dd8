"""Line-fitting benchmark: aerial_ldp.ransac against skimage.measure.ransac.

Same data (N points on y = 0.5 x + 20 with Gaussian noise, a fraction replaced
by uniform gross errors), the same perpendicular-distance threshold, the same
number of trials (no early stop on either side: skimage with
``stop_probability=1``, ours with ``FixedTrials``), one process, runs
interleaved; the best of ``--repeats`` runs is reported for each. Accuracy is
measured against the planted truth: inlier recall/precision, and the RMS
offset of the final line from the true line and from the "oracle" (least
squares on the planted inliers) over x in [0, 1000].

Run::

    python -m pipelines.bench_ransac            # N = 100,000, 50 % outliers, 200 trials

Profile one side with ``python -m pyinstrument -m pipelines.bench_ransac --only ours``.

References
----------
Fischler & Bolles (1981), Sec. II (the paradigm); docs/benchmarks.md.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import numpy as np

SLOPE, INTERCEPT, NOISE = 0.5, 20.0, 1.0


def make_data(n: int, outlier_frac: float, seed: int):
    """(n, 2) points and the (n,) mask of the planted inliers."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(0, 1000, n)
    y = SLOPE * x + INTERCEPT + rng.normal(0, NOISE, n)
    outlier = rng.random(n) < outlier_frac
    y[outlier] = rng.uniform(-100, 600, int(outlier.sum()))
    truth = np.abs(y - (SLOPE * x + INTERCEPT)) / np.hypot(1, SLOPE) <= 3 * NOISE
    return np.column_stack([x, y]), truth


@dataclass
class Row:
    name: str
    seconds: float
    trials: int
    hypotheses: int
    recall: float
    precision: float
    line_err: float        # RMS offset from the true line over x in [0, 1000]
    oracle_err: float      # the same, from least squares on the planted inliers

    @property
    def hyp_per_s(self) -> float:
        return self.hypotheses / self.seconds


_X = np.linspace(0, 1000, 1001)


def _line_y(direction, point):
    direction = np.asarray(direction, float) / np.linalg.norm(direction)
    return point[1] + (_X - point[0]) * direction[1] / direction[0]


def _oracle(pts, truth):
    from aerial_ldp import ransac

    nx, ny, c = ransac.LineModel.from_estimate(pts[truth]).params
    return _line_y((-ny, nx), (nx * c, ny * c))


def _accuracy(inliers, truth, direction, point, oracle):
    y = _line_y(direction, point)
    tp = np.count_nonzero(inliers & truth)
    rms = lambda d: float(np.sqrt(np.mean(d * d)))  # noqa: E731
    return (tp / max(1, truth.sum()), tp / max(1, inliers.sum()),
            rms(y - (SLOPE * _X + INTERCEPT)), rms(y - oracle))


def run_skimage(pts, truth, threshold, trials, seed, oracle) -> Row:
    from skimage.measure import LineModelND, ransac as sk_ransac

    t0 = time.perf_counter()
    model, inliers = sk_ransac(pts, LineModelND, 2, threshold, max_trials=trials,
                               stop_probability=1, rng=seed)
    seconds = time.perf_counter() - t0
    return Row("skimage.measure.ransac (LineModelND)", seconds, trials, trials,
               *_accuracy(inliers, truth, model.direction, model.origin, oracle))


def run_ours(pts, truth, threshold, trials, seed, oracle) -> Row:
    from aerial_ldp import ransac

    t0 = time.perf_counter()
    result = ransac.ransac(pts, ransac.LineModel, 2, threshold, rng=seed, sampler="uniform",
                           stopping=ransac.FixedTrials(trials))
    seconds = time.perf_counter() - t0
    nx, ny, c = result.model.params
    direction, point = (-ny, nx), (nx * c, ny * c)
    return Row("aerial_ldp.ransac.ransac (LineModel)", seconds, result.stats.trials,
               result.stats.hypotheses, *_accuracy(result.inliers, truth, direction, point, oracle))


def format_table(rows: list[Row], baseline: Row, args) -> str:
    head = (f"N = {args.n:,}, {args.outliers:.0%} outliers, threshold {args.threshold}, "
            f"{args.trials} trials each, best of {args.repeats} interleaved runs, seed {args.seed}\n\n"
            "| implementation | time per run (s) | hypotheses/s | speed-up | inlier recall | inlier precision "
            "| line error vs truth | line error vs oracle |\n|---|---|---|---|---|---|---|---|")
    lines = [head]
    for r in rows:
        lines.append(f"| {r.name} | {r.seconds:.3f} | {r.hyp_per_s:,.0f} | {baseline.seconds / r.seconds:.1f}x "
                     f"| {r.recall:.4f} | {r.precision:.4f} | {r.line_err:.4f} | {r.oracle_err:.4f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100_000)
    parser.add_argument("--outliers", type=float, default=0.5)
    parser.add_argument("--threshold", type=float, default=3.0)
    parser.add_argument("--trials", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--only", choices=["ours", "skimage"], default=None)
    args = parser.parse_args(argv)
    pts, truth = make_data(args.n, args.outliers, args.seed)
    oracle = _oracle(pts, truth)
    runners = {"ours": run_ours, "skimage": run_skimage}
    if args.only:
        runners = {args.only: runners[args.only]}
    best: dict[str, Row] = {}
    for _ in range(args.repeats):
        for key, fn in runners.items():
            row = fn(pts, truth, args.threshold, args.trials, args.seed, oracle)
            if key not in best or row.seconds < best[key].seconds:
                best[key] = row
    rows = list(best.values())
    print(format_table(rows, best.get("skimage", rows[0]), args))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
