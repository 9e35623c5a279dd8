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
candidate that brings new points. After the search it settles the final
consensus at a fixed point with the expected errors widened by the robust
scale of the residuals, scales the covariance by the variance factor when
the residuals say the claims were too small (or significantly too large),
gives a pose flagged ``weak`` to a final consensus of 5 (4 with an agreeing
navigation prior), and uses a ``prior`` (:class:`~aerial_ldp.ld.inputs.PosePrior`)
as weighted pseudo-observations (:mod:`aerial_ldp.ld.final`); when the prior
refuses the answer of the search (or there is none), it searches once more
among the candidates consistent with the prior (:mod:`aerial_ldp.ld.gate`).

References
----------
Fischler & Bolles (1981), Sec. IV.A (the algorithm), Sec. IV.C-D (its
experiments), Sec. II.B-C (k and t).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from aerial_ldp.errors import InputError
from aerial_ldp.ld.inputs import PosePrior, camera_of, p3p_function, validate
from aerial_ldp.ld.options import LDOptions, _resolve_options, consensus_threshold
from aerial_ldp.ld.final import WEAK_BELOW, Refused, final_fit
from aerial_ldp.ld.gate import prior_gate
from aerial_ldp.ld.refine import extension_chi2, lean_result, refine_lean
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
    weak : bool
        A pose from fewer than six consensus members (``min_consensus``):
        its covariance is honest (never scaled below a priori) but few
        checks guard it against a wrong consensus.
    variance_factor : float
        ``sigma0^2`` of the matches (image residuals at the image-only pose,
        ``2n - 6`` dof, no prior rows: it scales the matches' sigmas, never
        the prior's); under ``"self_calibration"`` the camera adjustment's
        (the image rows over their share of its redundancy, applied only
        above 1, to the matches' sigmas).
    covariance_source : str
        What scaled ``covariance``: ``"apriori"`` (the expected errors taken
        as they are), ``"aposteriori"`` (always ``sigma0^2``: ``sigma`` not
        given, paper preset) or ``"variance_factor"`` (``sigma0^2`` because
        the residuals disagree with the expected errors). ``"self_calibration"``: set by
        :mod:`aerial_ldp.georef.passes` when the pose was adjusted with an uncertain
        camera (:func:`aerial_ldp.solvers.self_calibration.resection_with_intrinsics`).
    sigma_scale : float
        Robust scale by which the final consensus test widened the expected
        errors (1: the claims held).
    prior_used : bool
        The navigation prior entered the final least squares: it agrees with
        the image-only centre, and the frame is weak or its image-only std
        reaches ``prior_min_std_ratio`` of the prior's sigma on some axis.
    prior_d2 : float
        Squared Mahalanobis distance of the image-only centre from the
        prior's (NaN without a prior); above 16.27 (chi-square 3 dof, 99.9 %)
        the prior is not used (and a weak frame gets no pose).
    profile_gain : float
        Weak poses: the largest factor by which a principal axis of the
        centre covariance (std) was widened so that its 99.9 % ellipsoid
        holds the profile-likelihood region (:mod:`aerial_ldp.ld.profile`);
        1 where the quadratic model of the cost holds, and on every frame
        that is not weak.
    rival_sets : int
        Weak poses: other sets of as many members, one member swapped for
        another landmark, that fit as well (global chi-square test, 99.9 %;
        :mod:`aerial_ldp.ld.rivals`). The best-fitting set is the answer and
        the others' offsets, weighted by their likelihood, widen its
        covariance.
    rival_probability : float
        The weight of those other sets together (0: no rival).
    prior_gated : bool
        The first search's answer was refused (no consensus of
        ``min_consensus_with_prior`` members, or a weak pose that disagrees
        with the prior) and the answer is that of a second search among
        the candidates consistent with the prior (``LDOptions.prior_gate``,
        :mod:`aerial_ldp.ld.gate`). ``stats`` and ``first_consensus`` are
        then the second search's; ``triples_considered`` and
        ``positions_considered`` count both.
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
    weak: bool = False
    variance_factor: float = float("nan")
    covariance_source: str = ""
    sigma_scale: float = 1.0
    prior_used: bool = False
    prior_d2: float = float("nan")
    profile_gain: float = 1.0
    rival_sets: int = 0
    rival_probability: float = 0.0
    prior_gated: bool = False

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
            "weak": self.weak,
            "variance_factor": self.variance_factor,
            "covariance_source": self.covariance_source,
            "sigma_scale": self.sigma_scale,
            "prior_used": self.prior_used,
            "profile_gain": self.profile_gain,
            "rival_sets": self.rival_sets,
            "rival_probability": self.rival_probability,
            "prior_gated": self.prior_gated,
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
    prior: PosePrior | None = None,
    covariance=None,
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
    prior : PosePrior, optional
        Navigation prior (centre and/or heading, pitch, roll with their
        sigmas, world frame): weighted pseudo-observations in the final
        least squares when the image-only centre agrees with it
        (``use_prior``; not in the paper preset). When it refuses the
        search's weak pose, or the search found no consensus large enough,
        a second search keeps only the candidates consistent with it
        (``prior_gate``; ``LDResult.prior_gated``).
    covariance : (N, 2, 2) array, optional
        Each tuple's expected image error as a covariance, px^2, when it is
        not the same in every direction (a landmark's uncertain height moves
        its image along one line, :mod:`aerial_ldp.frontend.control`): the
        final consensus test (``final_fit="settle"``) uses it, while the
        search and the least-squares weights use ``sigma`` (which should
        then bound it: the square root of its largest eigenvalue).
    **overrides
        Any :class:`LDOptions` field, applied on top of ``options``.

    Returns
    -------
    LDResult
        ``ok=False`` with a ``reason`` (and no pose) when fewer tuples than
        ``min_consensus`` (paper: 6; default 5, 4 with a prior), collinear
        landmarks, a final consensus below that, or a weak pose that
        disagrees with the prior. A pose from fewer than six members has
        ``weak=True``.

    Raises
    ------
    ValueError (InputError)
        NaN rows, wrong shapes or lengths, ``sigma <= 0``, an unknown camera,
        a ``prior`` that is not a :class:`PosePrior` or with ``use_prior``
        off; the message names the argument.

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
    point_cov = _point_covariance(covariance, N)
    if prior is not None:
        if not isinstance(prior, PosePrior):
            raise InputError(f"`prior` must be an aerial_ldp.ld.PosePrior, got "
                             f"{type(prior).__name__}")
        if not opts.use_prior:
            raise InputError("`prior` given but `use_prior` is False (the paper preset has no "
                             "navigation prior): pass use_prior=True or no prior")
    mc = opts.min_consensus if prior is None else opts.min_consensus_with_prior
    if N < mc:
        return _fail(f"{N} correspondences: RANSAC/LD needs at least {mc}", N, opts=opts)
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
    outcome = search(X, uv, s, cam, opts, p3p_batch, sampler, stopping, chi2, t_accept, rng, mc)
    result, refused = _answer(outcome, X, uv, s, cam, opts, chi2, mc, sigma_given, prior,
                              point_cov)
    if not (refused and opts.prior_gate is not None):
        return result
    # The prior refused the search's answer (or there was no answer): look for the best
    # consensus among the poses the navigation allows, the random stream continued.
    if isinstance(sampler, QuasiRandomSampler) and sampler.strata is not None:
        # good points crowded into one or two image cells are never drawn together from
        # three distinct cells: within the prior's gate the spread test alone will do
        sampler = QuasiRandomSampler(accept=accept)
    gated = search(X, uv, s, cam, opts, p3p_batch, sampler, stopping, chi2, t_accept, rng, mc,
                   gate=prior_gate(prior, opts.prior_gate, cam))
    second, _ = _answer(gated, X, uv, s, cam, opts, chi2, mc, sigma_given, prior, point_cov)
    second.prior_gated = True
    second.triples_considered += result.triples_considered
    second.positions_considered += result.positions_considered
    if not second.ok:
        second.reason = f"{result.reason}; searched again within the prior: {second.reason}"
    return second


def _point_covariance(covariance, n: int) -> np.ndarray | None:
    """``locate``'s ``covariance`` checked: (n, 2, 2), finite, symmetric, positive definite."""
    if covariance is None:
        return None
    c = np.asarray(covariance, dtype=float)
    if c.shape != (n, 2, 2):
        raise InputError(f"`covariance` must have shape ({n}, 2, 2), got {c.shape}")
    det = c[:, 0, 0] * c[:, 1, 1] - c[:, 0, 1] * c[:, 1, 0]
    if not (np.all(np.isfinite(c)) and np.allclose(c[:, 0, 1], c[:, 1, 0])
            and np.all(c[:, 0, 0] > 0) and np.all(det > 0)):
        raise InputError("`covariance` must hold finite, symmetric, positive definite 2 x 2 "
                         "matrices")
    return c


def _answer(outcome, X, uv, s, cam, opts, chi2, mc, sigma_given, prior,
            point_cov=None) -> tuple[LDResult, bool]:
    """``(LDResult, refused)`` of one search; ``refused``: no pose, and the prior could
    help find one (no consensus of ``mc`` members, or a weak pose it disagrees with)."""
    N = len(X)
    stats = outcome.stats
    common = dict(triples_considered=stats.trials, positions_considered=stats.hypotheses,
                  first_consensus=stats.best_consensus)
    helps = prior is not None
    if outcome.R is None:
        return _fail(f"no P3P candidate in {stats.trials} triples (degenerate geometry?)", N,
                     stats, opts, **common), False
    if stats.best_consensus < mc and outcome.refined is None:
        return _fail(f"the largest consensus has {stats.best_consensus} members, fewer than {mc}",
                     N, stats, opts, **common), helps
    chi2_ext = extension_chi2(opts, chi2)
    if outcome.refined is not None:
        lean, mask, history = outcome.refined, outcome.refined_mask, outcome.refine_history
    else:
        lean, mask, history = refine_lean(X, uv, s, cam, (outcome.R, outcome.t), outcome.mask,
                                          chi2_ext, opts.max_refinements, mc)
        stats.refinements += len(history)
    if lean is None:
        return _fail(f"the least-squares fit left {int(mask.sum())} consensus members "
                     f"(fewer than {mc}) or failed", N, stats, opts, consensus_history=history,
                     **common), helps
    if opts.final_fit == "paper" and prior is None and opts.covariance_scale != "variance_factor":
        # the paper's step (5) as the search ended it
        fit = lean_result(lean, opts.covariance_scale, sigma_given)
        pose, covariance, sigma0 = fit.pose, fit.covariance, fit.sigma0
        extra = dict(variance_factor=fit.sigma0 ** 2, covariance_source=fit.covariance_scale)
    else:
        out, more = final_fit(X, uv, s, cam, lean, mask, chi2_ext,
                              max_rounds=2 * opts.max_refinements, min_members=mc,
                              settle=opts.final_fit == "settle",
                              covariance_scale=opts.covariance_scale, sigma_given=sigma_given,
                              prior=prior, prior_min_std_ratio=opts.prior_min_std_ratio,
                              point_cov=point_cov)
        history = history + more
        stats.refinements += len(more)
        if isinstance(out, str):
            return _fail(out, N, stats, opts, consensus_history=history, **common), \
                helps and isinstance(out, Refused)
        mask, pose, covariance = out.mask, out.pose, out.covariance
        sigma0 = math.sqrt(out.variance_factor) if out.variance_factor >= 0 else math.nan
        extra = dict(variance_factor=out.variance_factor, covariance_source=out.covariance_source,
                     sigma_scale=out.sigma_scale, prior_used=out.prior_used,
                     prior_d2=out.prior_d2, profile_gain=out.profile_gain,
                     rival_sets=out.rival_sets, rival_probability=out.rival_probability)
    stats.num_inliers = int(mask.sum())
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
        covariance=covariance,
        std=pose_std(pose, covariance),
        residuals=residuals,
        sigma0=sigma0,
        consensus_history=history,
        stats=stats,
        options=opts,
        weak=stats.num_inliers < WEAK_BELOW,
        **extra,
        **common,
    ), False

