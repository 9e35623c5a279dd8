"""RANSAC/LD: location determination from error-prone landmark matches (Sec. IV.A).

``locate(points_world, pixels, camera)`` returns the camera's pose, the
consensus set, the 6x6 covariance and the standard deviations of X, Y, Z,
heading, pitch and roll, or ``ok=False`` with a reason. The steps are those
of Sec. IV.A:

1. triples drawn quasi-randomly with a reasonable spatial spread
   (:class:`aerial_ldp.ransac.samplers.QuasiRandomSampler`: one point per
   image cell of a 3x3 grid, tiny or near-collinear image triangles refused);
2. closed-form P3P (``solvers.p3p_batch``), every solution a separate
   candidate ("camera positions considered");
3. the candidate's error from the expected error of its three image points
   (default 1 px): by perturbation as the paper says, or analytically
   (:mod:`aerial_ldp.ld.consensus`);
4. for every control point an image-plane error ellipse (candidate
   uncertainty + the point's own expected error) of size ``chi2_2(G)``;
   inside -> consensus member; behind the camera -> never;
5. consensus >= t -> least-squares space resection
   (:func:`aerial_ldp.solvers.resection.resection`), then the consensus is
   extended with the refined pose and refitted until stable;
6. after ``k = ceil(log(1-G) / log(1-w^3))`` triples the largest consensus is
   used; fewer than six members -> ``ok=False``, never a pose.

Presets: ``"paper"`` is exactly the above (perturbation step 3, count
scoring, accept at the first consensus >= t, k from the given w).
``"default"`` (beyond the paper, chosen from the measurements in docs/ld.md)
keeps steps 1-5 but does not stop at the first consensus >= t: it keeps
sampling under the exact (hypergeometric) stopping rule, uses the analytic
step 3, scores candidates by MSAC, caps the candidate-induced uncertainty a
point may have and still join (15 px), and locally optimises every new best
candidate that brings new points.

References
----------
Fischler & Bolles (1981), Sec. IV.A (the algorithm), Sec. IV.C-D (its
experiments), Sec. II.B-C (k and t).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from aerial_ldp.ld.inputs import camera_of, p3p_function, validate
from aerial_ldp.ld.options import LDOptions, _resolve_options, consensus_threshold
from aerial_ldp.ld.refine import extension_chi2, refine_consensus
from aerial_ldp.ld.search import image_strata, search, spread_accept
from aerial_ldp.camera import Pose
from aerial_ldp.ransac.options import RansacStats
from aerial_ldp.ransac.samplers import ProsacSampler, QuasiRandomSampler, UniformSampler
from aerial_ldp.ransac.stopping import PaperTrials, make_stopping
from aerial_ldp.solvers.resection import pose_std

__all__ = ["LDResult", "locate"]


@dataclass
class LDResult:
    """Outcome of :func:`locate`.

    Attributes
    ----------
    ok : bool
        A pose was determined. ``False`` comes with a ``reason`` and no pose.
    reason : str
    pose : Pose or None
        ``cam_from_world``.
    center : (3,) array or None
        Centre of perspective, world metres.
    consensus : (N,) bool array
        The final consensus set.
    covariance : (6, 6) array or None
        Of (X, Y, Z, theta_x, theta_y, theta_z), theta the rotation vector
        of a left perturbation of ``cam_from_world`` (camera axes); metres,
        radians (see :mod:`aerial_ldp.solvers.resection`).
    std : dict
        Standard deviations ``X, Y, Z`` (m) and ``heading, pitch, roll`` (rad,
        :func:`aerial_ldp.camera.heading_pitch_roll` conventions).
    triples_considered, positions_considered : int
        Table I's columns: triples tried, P3P solutions scored.
    residuals : (N, 2) array or None
        Observed minus predicted pixels of every tuple under the final pose.
    sigma0 : float
        A-posteriori standard deviation of unit weight of the final fit.
    first_consensus : int
        Size of the consensus of the candidate that was accepted (or the best).
    consensus_history : list of int
        Consensus size after each least-squares fit (Sec. IV.E's story:
        "a consensus set of 17 on the first triple ... extended ... to 22").
    stats : RansacStats
        Trials, hypotheses, why sampling stopped, ...
    options : LDOptions
    """

    ok: bool
    reason: str = ""
    pose: Pose | None = None
    center: np.ndarray | None = None
    consensus: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    covariance: np.ndarray | None = None
    std: dict = field(default_factory=dict)
    triples_considered: int = 0
    positions_considered: int = 0
    residuals: np.ndarray | None = None
    sigma0: float = float("nan")
    first_consensus: int = 0
    consensus_history: list = field(default_factory=list)
    stats: RansacStats = field(default_factory=RansacStats)
    options: LDOptions | None = None

    def __bool__(self) -> bool:
        return bool(self.ok)

    @property
    def num_consensus(self) -> int:
        return int(np.count_nonzero(self.consensus))

    def summary(self) -> dict:
        """JSON-friendly dict of the main figures."""
        return {
            "ok": self.ok,
            "reason": self.reason,
            "center": None if self.center is None else [float(v) for v in self.center],
            "std": dict(self.std),
            "consensus": self.num_consensus,
            "first_consensus": self.first_consensus,
            "consensus_history": list(self.consensus_history),
            "triples_considered": self.triples_considered,
            "positions_considered": self.positions_considered,
            "stop_reason": None if self.stats.stop_reason is None else str(self.stats.stop_reason),
            "options": None if self.options is None else asdict(self.options),
        }


def _collinear(X: np.ndarray) -> bool:
    """All landmarks on one line (or one point): ``sv[1] <= 1e-9 sv[0]`` of the centred X.

    The SVD (~0.03 ms) runs only when a closed-form bound cannot decide:
    with ``S = Xc^T Xc`` (eigenvalues ``l1 >= l2 >= l3``, the squared
    singular values), ``l1 <= tr S`` and ``l1 l2 <= c2`` (the sum of the
    principal 2x2 minors, ``<= 3 l1 l2``), so ``c2 > 3e-6 (tr S)^2`` proves
    ``l2 / l1 > 1e-6``, i.e. ``sv[1] / sv[0] > 1e-3``: far from collinear,
    the same answer as the SVD's, whatever the rounding.
    """
    centred = X - X.sum(axis=0) / len(X)  # X.mean(axis=0)'s arithmetic, without its wrapper
    S = centred.T @ centred
    tr = S[0, 0] + S[1, 1] + S[2, 2]
    c2 = (S[0, 0] * S[1, 1] - S[0, 1] ** 2 + S[0, 0] * S[2, 2] - S[0, 2] ** 2
          + S[1, 1] * S[2, 2] - S[1, 2] ** 2)
    if tr > 0 and c2 > 3e-6 * tr * tr:
        return False
    sv = np.linalg.svd(centred, compute_uv=False)
    return bool(sv[0] == 0 or sv[1] <= 1e-9 * sv[0])


def _fail(reason, N, stats=None, opts=None, **kw) -> LDResult:
    return LDResult(ok=False, reason=reason, consensus=np.zeros(N, bool),
                    stats=stats if stats is not None else RansacStats(num_data=N), options=opts,
                    **kw)


def locate(
    points_world,
    pixels,
    camera,
    *,
    sigma=None,
    outlier_prob: float | None = None,
    confidence: float | None = None,
    rng=None,
    scores=None,
    options: LDOptions | str | None = None,
    **overrides,
) -> LDResult:
    """Camera pose from landmark-to-image correspondences with gross errors (RANSAC/LD).

    Parameters
    ----------
    points_world : (N, 3) array
        Control points, local world frame (ENU metres).
    pixels : (N, 2) array
        Their measured image positions (package convention: the centre of the
        top-left pixel is (0.5, 0.5)).
    camera : Camera
        Focal length and principal point (a ``Camera.as_dict()`` dict works too).
    sigma : float or (N,) array, optional
        Expected image error of each tuple, pixels (the optional 6th element
        of the paper's 6-tuples); default ``options.sigma_default`` = 1 px.
    outlier_prob : float, optional
        ``1 - w``; default ``options.outlier_prob`` (0.5).
    confidence : float, optional
        ``G``; default ``options.confidence`` (0.99).
    rng : seed or Generator, optional
        Anything ``np.random.default_rng`` accepts; results are reproducible.
    scores : (N,) array, optional
        Match quality (e.g. correlation peak), higher is better; with
        ``sampler="prosac"`` triples are drawn PROSAC-style from the
        best-scored tuples first (ignored by the other samplers).
    options : LDOptions or {"default", "paper"}, optional
        A preset name or full options; default ``"default"``.
    **overrides
        Any :class:`LDOptions` field, applied on top of ``options``.

    Returns
    -------
    LDResult
        ``ok=False`` with a ``reason`` (and no pose) when fewer than six
        tuples, collinear landmarks, or a final consensus below six.

    Raises
    ------
    ValueError (InputError)
        NaN rows, wrong shapes or lengths, ``sigma <= 0``, an unknown camera;
        the message names the argument.

    References
    ----------
    Fischler & Bolles (1981), Sec. IV.A.

    Examples
    --------
    >>> import numpy as np
    >>> from aerial_ldp import Camera, Pose, locate
    >>> cam = Camera.aerial_default()
    >>> truth = Pose.from_center(np.diag([1.0, -1.0, -1.0]), [0.0, 0.0, 1219.2])
    >>> rng = np.random.default_rng(1)
    >>> X = rng.uniform([-500, -500, -30], [500, 500, 30], (30, 3))
    >>> uv = cam.project(X, truth) + rng.normal(0, 1, (30, 2))
    >>> uv[:6] = rng.uniform(0, 2000, (6, 2))          # six gross errors
    >>> res = locate(X, uv, cam, rng=0)
    >>> res.ok, bool(np.linalg.norm(res.center - truth.center) < 5)
    (True, True)
    """
    opts = _resolve_options(options, outlier_prob, confidence, overrides)
    cam = camera_of(camera)
    X, uv, s, q = validate(points_world, pixels, sigma, scores, opts.sigma_default)
    N = len(X)
    if N < 6:
        return _fail(f"{N} correspondences: RANSAC/LD needs at least 6", N, opts=opts)
    if _collinear(X):
        return _fail("the landmarks are collinear (or coincident): the pose is undetermined",
                     N, opts=opts)

    rng = np.random.default_rng(rng)
    w = 1.0 - opts.outlier_prob
    G = opts.confidence
    # chi-square quantile, 2 dof: closed form -2 ln(1 - G).
    chi2 = float(-2.0 * math.log1p(-(opts.ellipse_confidence or G)))
    t_accept = None
    if opts.accept_consensus == "paper":
        t_accept = consensus_threshold(N, w)
    elif opts.accept_consensus is not None:
        t_accept = int(opts.accept_consensus)

    if opts.stopping == "paper":
        stopping = PaperTrials(w=w, z=G) if w < 1 else PaperTrials(w=1.0, z=G)
    else:
        stopping = make_stopping(opts.stopping, G)

    accept = spread_accept(uv, opts.min_area_frac, opts.min_shape)
    sampler_name = opts.sampler
    if sampler_name == "prosac" and q is None:
        sampler_name = "spread"
    if sampler_name == "prosac":
        sampler = ProsacSampler(q)
    elif sampler_name == "uniform":
        sampler = UniformSampler()
    else:
        strata = image_strata(uv, cam, opts.grid)
        if np.count_nonzero(np.bincount(strata)) < 3:
            strata = None
        sampler = QuasiRandomSampler(accept=accept, strata=strata)

    p3p_batch = p3p_function(opts.p3p)
    sigma_given = sigma is not None
    outcome = search(X, uv, s, cam, opts, p3p_batch, sampler, stopping, chi2, t_accept, rng,
                     sigma_given)
    stats = outcome.stats
    common = dict(triples_considered=stats.trials, positions_considered=stats.hypotheses,
                  first_consensus=stats.best_consensus)
    if outcome.R is None:
        return _fail(f"no P3P candidate in {stats.trials} triples (degenerate geometry?)", N,
                     stats, opts, **common)
    if stats.best_consensus < 6 and outcome.refined is None:
        return _fail(f"the largest consensus has {stats.best_consensus} members, fewer than 6",
                     N, stats, opts, **common)
    if outcome.refined is not None:
        fit, mask, history = outcome.refined, outcome.refined_mask, outcome.refine_history
    else:
        fit, mask, history = refine_consensus(X, uv, s, cam, Pose(outcome.R, outcome.t),
                                              outcome.mask, extension_chi2(opts, chi2),
                                              opts.max_refinements,
                                              opts.covariance_scale, sigma_given)
        stats.refinements += len(history)
    if fit is None:
        return _fail(f"the least-squares fit left {int(mask.sum())} consensus members "
                     f"(fewer than 6) or failed", N, stats, opts, consensus_history=history, **common)
    stats.num_inliers = int(mask.sum())
    pose = fit.pose
    # Camera.project's arithmetic without its argument checks (X is validated).
    x_cam = X @ pose.R.T + pose.t
    z = x_cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        predicted = cam.focal_px * x_cam[:, :2] / z[:, None] + cam.principal_point
    predicted[z <= 0] = np.nan
    residuals = uv - predicted
    return LDResult(
        ok=True,
        reason="",
        pose=pose,
        center=pose.center,
        consensus=mask,
        covariance=fit.covariance,
        std=pose_std(pose, fit.covariance),
        residuals=residuals,
        sigma0=fit.sigma0,
        consensus_history=history,
        stats=stats,
        options=opts,
        **common,
    )

