"""Match, locate, and match again from the pose: the correlator and RANSAC/LD in passes.

A navigation prior predicts each landmark only as well as its sigmas allow;
once RANSAC/LD has a pose, the landmarks can be predicted to a pixel or two
(the pose's covariance propagated to the image), matched again in narrow
windows with templates warped by that pose, and the pose solved again. A
wide prior (a heading sigma of several degrees) gets a first pass of its
own (:func:`aerial_ldp.frontend.candidates.match_candidates`: heading cells, the
most distinctive landmarks, several peaks each for RANSAC/LD to sort out).

Lives here, above the front end and RANSAC/LD, because it runs both.

References
----------
Fischler & Bolles (1981), Sec. IV.A (RANSAC/LD; step (4): error ellipses
propagated from a pose) and Sec. IV.E (landmarks located by the correlator).
"""

from __future__ import annotations

import numbers
import time
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from aerial_ldp.camera import Camera, IntrinsicsPrior, heading_pitch_roll
from aerial_ldp.errors import InputError
from aerial_ldp.frontend.database import LandmarkDatabase
from aerial_ldp.frontend.candidates import match_candidates
from aerial_ldp.frontend.match import Matches, match_frame
from aerial_ldp.frontend.match_options import MatchOptions
from aerial_ldp.frontend.predict import NavPrior
from aerial_ldp.geo.frame import LocalFrame
from aerial_ldp.ld import LDOptions, LDResult, PosePrior, locate
from aerial_ldp.georef.camera_adjustment import adjust_with_camera, own_sigma, remaining_sigma
from aerial_ldp.solvers.resection import hpr_covariance

__all__ = ["PassOptions", "PassResult", "match_and_locate", "own_sigma", "pose_prior_of"]

# chi-square, 6 degrees of freedom, 99.9 %: a pose further from the navigation prior
# (in the prior's and its own covariances) is not taken as the next pass's prior
_CHI2_6 = 22.46


@dataclass(frozen=True)
class PassOptions:
    """How :func:`match_and_locate` chains the matcher and RANSAC/LD.

    Parameters
    ----------
    repredict : int
        Narrow passes at most: the landmarks predicted from the last pose
        (its covariance, ``window_scale`` x its standard deviations) and
        matched again. 0: one pass (match, locate), as the paper.
    settle_px : float
        Stop when a pass moved no matched landmark's predicted pixel by more
        than this. A correlation peak's subpixel fit is biased towards whole
        pixels by up to ~0.1 px, the same way over neighbouring landmarks
        when the templates are warped by an offset pose; a pass from a pose
        within a fraction of a pixel removes that (measured: a same-date
        frame located 0.08 m off against a 0.02 m standard deviation after
        one narrow pass, 0.03 m after two).
    window_scale : float
        Pose standard deviations are multiplied by this for the windows (the
        covariance of a consensus with a few near misses is optimistic).
    wide_heading_deg : float
        A prior whose heading sigma exceeds this starts with the first pass of
        :func:`aerial_ldp.frontend.candidates.match_candidates`; its pose counts
        only when a narrow pass confirms it.
    first_pass_landmarks, first_pass_candidates : int
        ``count`` and ``candidates`` of that first pass.
    heading_step_deg : float
        Its heading cells.
    retry_off_frame_sigma : float
        When the prior's pass (or the first pass) gives no pose, the frame is
        matched again with ``MatchOptions.off_frame_sigma`` this (landmarks
        predicted off the frame by up to this many predicted standard
        deviations are searched too; a wide prior's first pass with twice
        ``first_pass_landmarks``) and solved again; 0: no retry. Measured
        with ``pipelines.bench_real`` (docs/frontend.md, "Passes"): the two
        `odm-pair` frames a 5 m / 2 deg prior left with no pose (their
        reference covers the frame's edge) are located, and the `odm` frame
        the wide prior left; always on, it also put near misses on the
        frame's edge into the final consensus.
    retry_lens_k1 : tuple of float
        When the camera's k1 is uncertain (``camera_sigma``) and those passes
        give no pose, the first pass again (off the frame's edge as the retry)
        with the camera's k1 moved by each of these multiples of its sigma
        (:meth:`aerial_ldp.camera.IntrinsicsPrior.radial_hypotheses`); the
        largest consensus (of a pose that is not weak) the navigation prior
        agrees with is taken, the
        passes after it predict with its camera and the pose is adjusted from
        the given one. ``()``: none. Measured with ``pipelines.bench_real``
        (docs/frontend.md, "Passes"): the DJI frame whose landmarks lie on its
        edge (k1 -0.27), with only its EXIF focal length, matched 3
        landmarks; with k1 -0.2 (two sigmas of an EXIF camera) it is located.
        A frame that cannot be located at all (water, off the reference) with
        such a camera pays three more first passes over twice the landmarks
        and nine RANSAC/LD runs.
    narrow_similarity : {None, "ncc", "cfog"}
        The narrow passes' similarity when the matcher's is ``"auto"``;
        None (the default): the one ``"auto"`` chose on the first pass.
        ``"cfog"`` there, measured with ``pipelines.bench_real``: the
        same-day NGI strips (where ``"auto"`` keeps NCC) from 194 to 202
        correct matches and from 3 gross matches in the final consensus to
        0, no other pair's consensus changed; but 0.74 CPU s more per 2000 px
        frame of 140 landmarks (``pipelines.bench_frame_sizes``: correlation
        0.16 s with NCC, 0.89 s with CFOG), so it is not the default.
    wide_narrow_similarity : {None, "ncc", "cfog"}
        The same after a wide prior's candidates pass (which decides none;
        ``narrow_similarity`` first when given): ``"cfog"`` (the default).
        In the narrow windows after it ``"auto"`` keeps NCC on most frames
        of another date, whose peaks there are less accurate. Measured with
        ``pipelines.bench_real`` from the wide prior (docs/frontend.md,
        "Passes"): ``odm-soft`` 171 to 180 correct matches and from 72 gross
        matches in the final consensus to 48, ``odm`` 9 to 8; ``odm-pair``
        68 to 64 and 2 to 4; the synthetic frames of another date the same;
        the time per frame the same (the candidates pass dominates). None:
        ``"auto"`` decides on the first narrow pass.
    """

    repredict: int = 2
    settle_px: float = 0.1
    window_scale: float = 2.0
    wide_heading_deg: float = 3.0
    first_pass_landmarks: int = 36
    first_pass_candidates: int = 3
    heading_step_deg: float = 8.0
    narrow_similarity: str | None = None
    wide_narrow_similarity: str | None = "cfog"
    retry_off_frame_sigma: float = 3.0
    retry_lens_k1: tuple = (-1.0, 1.0, -2.0)

    def __post_init__(self) -> None:
        if int(self.repredict) < 0:
            raise InputError("`repredict` must be an integer >= 0")
        for name in ("narrow_similarity", "wide_narrow_similarity"):
            if getattr(self, name) not in (None, "ncc", "cfog"):
                raise InputError(f"`{name}` must be None, 'ncc' or 'cfog', got "
                                 f"{getattr(self, name)!r}")
        if not self.retry_off_frame_sigma >= 0:
            raise InputError("`retry_off_frame_sigma` must be >= 0")
        try:
            steps = tuple(self.retry_lens_k1)
        except TypeError:
            raise InputError("`retry_lens_k1` must be a sequence of multiples of the k1 sigma, "
                             f"got {self.retry_lens_k1!r}") from None
        if not all(isinstance(v, numbers.Real) and not isinstance(v, (bool, np.bool_))
                   and np.isfinite(v) and v != 0 for v in steps):
            raise InputError("`retry_lens_k1` must be non-zero finite multiples of the k1 sigma, "
                             f"got {self.retry_lens_k1!r}")
        object.__setattr__(self, "retry_lens_k1", tuple(float(v) for v in steps))
        for name in ("settle_px", "window_scale", "wide_heading_deg", "heading_step_deg"):
            if not float(getattr(self, name)) > 0:
                raise InputError(f"`{name}` must be positive")

    @classmethod
    def single(cls) -> "PassOptions":
        """One pass, no first pass for wide priors (the paper's correlator, then RANSAC/LD)."""
        return cls(repredict=0, wide_heading_deg=float("inf"), retry_off_frame_sigma=0.0,
                   retry_lens_k1=())


@dataclass
class PassResult:
    """Outcome of :func:`match_and_locate`.

    Attributes
    ----------
    matches : Matches
        The matches RANSAC/LD solved last (those of ``ld``).
    ld : LDResult or None
        None when fewer than four landmarks matched.
    passes : list of dict
        Per pass: ``kind`` (``"prior"``, ``"first"`` or ``"pose"``), matches,
        consensus, ``ok`` and why a pass was not taken.
    timings : dict
        Seconds spent in the matcher (``"correlation"``) and in RANSAC/LD
        (``"ransac_ld"``), summed over the passes.
    camera : Camera or None
        The camera of ``ld``'s pose: the given one, or the one adjusted with
        it (``camera_sigma``).
    camera_fit : dict or None
        That adjustment (:meth:`SelfCalibration.as_dict`, the sigmas it was
        given, and ``final``: False when it is a pass's, the final one having
        failed or the pose being weak); None when the camera was held exact.
    """

    matches: Matches
    ld: LDResult | None
    passes: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    camera: Camera | None = None
    camera_fit: dict | None = None


def pose_prior_of(nav: NavPrior) -> PosePrior:
    """The navigation prior as RANSAC/LD's pseudo-observations (centre and attitude
    with their sigmas, the same local ENU frame)."""
    return PosePrior(center=nav.center_enu, center_sigma=nav.sigma_center_m, hpr=nav.hpr,
                     hpr_sigma=nav.sigma_hpr_rad)


def _solve(matches: Matches, camera: Camera, rng, pose_prior, locate_options: dict,
           camera_sigma: IntrinsicsPrior | None = None):
    if len(matches) < 4:
        return None
    # RANSAC/LD solves in the ideal pinhole of the camera: pixels undistorted once
    ideal, sigma = camera.undistort_pixels(matches.pixels), matches.sigma_px
    # an adjusted lens may fold back in a corner no consensus member reached: the matches
    # past the fold have no ray, and take no part
    ray = np.all(np.isfinite(ideal), axis=1)
    if ray.sum() < 4:
        return None
    pixels = matches.pixels[ray]
    sigma = sigma[ray]
    # the final consensus test holds each match to the correlator's own expected error:
    # a landmark whose DEM height is off by more than that is left out, as the paper leaves
    # out the database's gross errors (Sec. IV.E); the weights include the landmark's own
    # uncertainty (frontend/control.py: a landmark on a rough DSM weighs less)
    test = own_sigma(matches)[ray]
    if camera.model != "SIMPLE_PINHOLE":
        scale = camera.pinhole_scale(pixels)
        sigma, test = sigma * scale, test * scale
    if camera_sigma:
        # an uncertain camera places a match in the pinhole only so well: the corners of
        # an approximate camera's frame (k1 unknown) by tens of pixels, its centre exactly
        lens = camera_sigma.pixel_sigma(camera, pixels)
        sigma, test = np.hypot(sigma, lens), np.hypot(test, lens)
    cov = None if matches.control_cov_px is None else test[:, None, None] ** 2 * np.eye(2)
    ld = locate(matches.points_world[ray], ideal[ray], camera.pinhole, sigma=sigma,
                scores=matches.score[ray], rng=rng, prior=pose_prior, covariance=cov,
                **locate_options)
    if ray.all():
        return ld
    consensus = np.zeros(len(ray), bool)
    consensus[ray] = ld.consensus
    residuals = None
    if ld.residuals is not None:
        residuals = np.full((len(ray), 2), np.nan)
        residuals[ray] = ld.residuals
    return replace(ld, consensus=consensus, residuals=residuals)


def _agrees(ld: LDResult | None, prior: NavPrior) -> bool:
    """A pose, and consistent with the navigation prior: the difference inside the 99.9 %
    region (6 dof) of the prior's and the pose's covariances together. A weak pose (an
    approximate camera adjusted from a few matches) may lie metres from a 1 m prior and
    still agree with it; held to the prior's sigmas alone, it would get no narrow pass,
    which is what would find it the matches to be better."""
    if ld is None or not ld.ok or ld.covariance is None or not np.all(np.isfinite(ld.covariance)):
        return False
    d = np.r_[ld.pose.center - prior.center_enu,
              (heading_pitch_roll(ld.pose) - prior.hpr + np.pi) % (2 * np.pi) - np.pi]
    s = prior.sigmas
    used = s > 0  # a zero sigma is a value given without an uncertainty
    C = (np.diag(s ** 2) + hpr_covariance(ld.pose, ld.covariance))[np.ix_(used, used)]
    try:
        return float(d[used] @ np.linalg.solve(C, d[used])) <= _CHI2_6
    except np.linalg.LinAlgError:
        return False


def _same_similarity(match_options: MatchOptions | None, last: Matches,
                     narrow: str | None = None) -> MatchOptions | None:
    """The narrow passes' options: with ``"auto"``, ``narrow`` (PassOptions.narrow_similarity)
    or, when that is None, what ``"auto"`` chose on the first pass of ``match_frame`` (in
    narrow windows NCC "recognises" most places of a frame of another date while its peaks
    there are less accurate than CFOG's). After the candidates pass, which decides nothing,
    the first narrow pass decides."""
    opt = match_options or MatchOptions()
    if narrow is not None and opt.similarity == "auto":
        return replace(opt, similarity=narrow)
    chosen = last.stats.get("similarity") if not last.stats.get("first_pass") else None
    if opt.similarity != "auto" or chosen not in ("ncc", "cfog"):
        return match_options
    return replace(opt, similarity=chosen)


def _note(kind: str, matches: Matches, ld: LDResult | None, **extra) -> dict:
    return {"kind": kind, "matches": len(matches),
            "consensus": int(ld.num_consensus) if ld is not None and ld.ok else 0,
            "ok": bool(ld is not None and ld.ok), **extra}


def match_and_locate(frame_image: np.ndarray, camera: Camera, prior: NavPrior,
                     database: LandmarkDatabase, frame: LocalFrame, *,
                     matcher: Callable = match_frame, match_options: MatchOptions | None = None,
                     locate_options: dict | None = None, pose_prior: PosePrior | None = None,
                     rng=None, options: PassOptions | None = None,
                     camera_sigma: IntrinsicsPrior | None = None) -> PassResult:
    """Landmarks matched and the pose located, in passes.

    1. **First**: with a heading sigma above ``wide_heading_deg``, the
       candidates pass (:func:`~aerial_ldp.frontend.candidates.match_candidates`);
       otherwise ``matcher`` with the navigation prior (its windows widened by an
       uncertain lens, ``camera_sigma``). RANSAC/LD on it. When that gives no
       pose, once more with the landmarks predicted off the frame
       (``retry_off_frame_sigma``; a wide prior's candidates pass over twice
       its landmarks); a retry that gives none either is listed, not taken.
       Still none, and the camera's k1 uncertain: the retry again with k1 moved
       by each of ``retry_lens_k1`` sigmas (``lens_k1`` in its note), each
       solved with the lens held exact at that k1 and half a sigma either side;
       the largest consensus the prior agrees with is taken (``solved_k1``).
    2. **Narrow** (up to ``repredict`` times): when the last pose agrees with the
       navigation prior (99.9 %, both covariances: :func:`_agrees`), the landmarks
       are predicted from it (:meth:`NavPrior.from_pose` with its covariance,
       ``window_scale`` x its sigmas), matched again by ``matcher`` and located;
       a pass that gives no pose, or one that disagrees with the prior, is not
       taken. Stops once the predictions move less than ``settle_px``.

    The candidates pass's own pose is never the result: when no narrow pass
    confirms it the frame is reported unlocated (``ld`` of that pass with
    ``ok=False``).

    Parameters
    ----------
    frame_image : (H, W) array
        Grey frame.
    camera : Camera
    prior : NavPrior
        Navigation prior (local ENU of ``frame``).
    database : LandmarkDatabase
    frame : LocalFrame
    matcher : callable
        ``matcher(frame_image, camera, prior, database, frame, options=...)``
        returning :class:`~aerial_ldp.frontend.match.Matches`.
    match_options : MatchOptions or None
    locate_options : dict or None
        Keywords of :func:`aerial_ldp.locate` (``options``, overrides). The
        ``"paper"`` preset runs one pass (:meth:`PassOptions.single`) unless
        ``options`` is given.
    pose_prior : PosePrior or None
        The navigation prior as RANSAC/LD's pseudo-observations (every pass).
    rng : seed or Generator
    options : PassOptions or None
    camera_sigma : IntrinsicsPrior or None
        How well ``camera`` is known. When any sigma is set, the final pose
        (six or more members: a weak pose keeps RANSAC/LD's answer and its
        widened covariance) is adjusted with the camera's focal length,
        principal point and lens terms as weighted observations
        (:func:`~aerial_ldp.solvers.self_calibration.resection_with_intrinsics`,
        on the raw pixels of the consensus, with the navigation prior's
        observations when RANSAC/LD used them): its covariance then carries
        the camera's uncertainty.

    Returns
    -------
    PassResult

    References
    ----------
    Fischler & Bolles (1981), Sec. IV.A, Sec. IV.E.
    """
    locate_options = dict(locate_options or {})
    if options is None:
        base = locate_options.get("options") or "default"
        paper = (base == "paper") if isinstance(base, str) else base == LDOptions.preset("paper")
        options = PassOptions.single() if paper else PassOptions()
    rng = np.random.default_rng(rng)
    passes: list[dict] = []
    clock = {"correlation": 0.0, "ransac_ld": 0.0}

    def timed(key, fn, *args, **kw):
        t0 = time.perf_counter()
        out = fn(*args, **kw)
        clock[key] += time.perf_counter() - t0
        return out

    wide = float(prior.sigma_hpr_rad[0]) > np.radians(options.wide_heading_deg)
    kind = "first" if wide else "prior"
    # the first pass's windows hold an uncertain lens's error too (the narrow passes
    # predict from a pose fitted through the camera, which has absorbed most of it)
    start = (replace(prior, camera_sigma=camera_sigma)
             if camera_sigma and prior.camera_sigma is None else prior)

    def first(opts, count=options.first_pass_landmarks, with_camera=camera):
        if wide:
            return timed("correlation", match_candidates, frame_image, with_camera, start,
                         database, frame, options=opts, count=count,
                         candidates=options.first_pass_candidates,
                         heading_step_deg=options.heading_step_deg)
        return timed("correlation", matcher, frame_image, with_camera, start, database, frame,
                     options=opts)

    matches = first(match_options)
    # an uncertain camera: each pass's pose adjusts it, the next pass predicts and solves with
    # the adjusted one and what is left of its uncertainty; the result's own adjustment
    # (below) ties it to the given camera again
    cam, cam_sigma = camera, camera_sigma if camera_sigma else None
    pass_fit = adjusted = None  # the last pass's adjustment of the camera, and its pose
    ld = timed("ransac_ld", _solve, matches, cam, rng, pose_prior, locate_options, cam_sigma)
    passes.append(_note(kind, matches, ld))
    given = match_options or MatchOptions()
    reach = replace(given, off_frame_sigma=max(given.off_frame_sigma,
                                               options.retry_off_frame_sigma))
    if (ld is None or not ld.ok) and options.retry_off_frame_sigma > given.off_frame_sigma:
        # no pose: the prior may have put the landmarks the frame shows just off it
        m2 = first(reach, 2 * options.first_pass_landmarks)
        ld2 = timed("ransac_ld", _solve, m2, cam, rng, pose_prior, locate_options, cam_sigma)
        passes.append(_note(kind, m2, ld2, off_frame_sigma=reach.off_frame_sigma))
        if ld2 is not None and ld2.ok:
            matches, ld = m2, ld2
        else:
            # both failed: the result keeps the prior's own pass, whose rejections say why
            passes[-1]["not_taken"] = "no pose"
    hypotheses = (camera_sigma.radial_hypotheses(camera, options.retry_lens_k1)
                  if camera_sigma and (ld is None or not ld.ok) else [])
    tried = []  # per hypothesis: the index of its note, its matches, its best solve or None
    for k1, lens in hypotheses:
        # still no pose, and the lens is not known: the frame's edge may lie a fifth of its
        # radius from where the given camera puts it, and its landmarks off the frame
        m2 = first(reach, 2 * options.first_pass_landmarks, with_camera=lens)
        # the lens is a hypothesis here, tested as RANSAC tests a pose: held exact, at its
        # k1 and half a sigma either side, the largest consensus the prior agrees with taken
        # (its sigma as every match's own error would make each triple's pose too uncertain
        # to gather any consensus: ld/options.py, max_model_px)
        solves = []  # (consensus, k1, ld, camera)
        for k1s, solve_with in [(k1, lens)] + camera_sigma.radial_hypotheses(lens, (-0.5, 0.5)):
            ld2 = timed("ransac_ld", _solve, m2, solve_with, rng, pose_prior, locate_options)
            if ld2 is not None and ld2.ok and not ld2.weak and _agrees(ld2, prior):
                solves.append((int(ld2.num_consensus), k1s, ld2, solve_with))
        mine = max(solves, key=lambda t: t[0], default=None)  # the first of the largest
        passes.append(_note(kind, m2, None if mine is None else mine[2],
                            off_frame_sigma=reach.off_frame_sigma, lens_k1=round(k1, 6),
                            **({} if mine is None else {"solved_k1": round(mine[1], 6)})))
        tried.append((len(passes) - 1, m2, mine))
    best = max((t for t in tried if t[2] is not None), key=lambda t: t[2][0], default=None)
    for at, _, mine in tried:
        if best is None or at != best[0]:
            passes[at]["not_taken"] = ("no pose" if mine is None
                                       else "an equal or larger consensus with another lens")
    if best is not None:
        _, matches, (_, _, ld, cam) = best
    confirmed = not wide
    narrow_options = None  # fixed by the first narrow pass taken (its similarity)
    # after the candidates pass (which decides nothing) the narrow passes' similarity
    narrow = options.narrow_similarity or (options.wide_narrow_similarity if wide else None)
    for _ in range(int(options.repredict)):
        if cam_sigma and ld is not None and ld.ok and not ld.weak:
            # before the prior judges it: a pose of an uncorrected lens can lie metres off
            refined, cam2, fit = timed("ransac_ld", adjust_with_camera, ld, matches, camera,
                                       camera_sigma, pose_prior)
            if fit is not None:
                ld, cam, cam_sigma, pass_fit = refined, cam2, remaining_sigma(fit), fit
                adjusted = ld
        if not _agrees(ld, prior):
            if ld is not None and ld.ok:
                passes[-1]["not_taken"] = "pose disagrees with the navigation prior (99.9 %)"
            break
        cov = options.window_scale**2 * hpr_covariance(ld.pose, ld.covariance)
        again = NavPrior.from_pose(ld.pose, cov)
        this = (narrow_options if narrow_options is not None
                else _same_similarity(match_options, matches, narrow))
        m2 = timed("correlation", matcher, frame_image, cam, again, database, frame,
                   options=this)
        ld2 = timed("ransac_ld", _solve, m2, cam, rng, pose_prior, locate_options, cam_sigma)
        passes.append(_note("pose", m2, ld2))
        if not _agrees(ld2, prior):
            passes[-1]["not_taken"] = ("no pose" if ld2 is None or not ld2.ok
                                       else "pose disagrees with the navigation prior (99.9 %)")
            break
        # over the landmarks the frame shows (the matched ones), not the whole view's
        Xm = m2.points_world
        moved = np.nanmax(np.linalg.norm(cam.project(Xm, ld2.pose)
                                         - cam.project(Xm, ld.pose), axis=1), initial=0.0)
        matches, ld, confirmed = m2, ld2, True
        if narrow_options is None:
            # the next passes keep this one's similarity: the one it was given, or the
            # one "auto" chose in it (after the candidates pass, which decides nothing);
            # m2's own stats name no similarity when it was given one
            narrow_options = (this if this is not None and this.similarity != "auto"
                              else _same_similarity(match_options, m2, narrow))
        passes[-1]["moved_px"] = round(float(moved), 3)
        if moved < options.settle_px:
            break
    if not confirmed and ld is not None and ld.ok:
        ld = LDResult(ok=False, reason="the first pass's pose was not confirmed by a narrow pass",
                      consensus=np.zeros(len(matches), bool), options=ld.options)
    # the camera of the pose: the final adjustment's; if that fails (or the pose is weak),
    # the one the last pass solved with, adjusted by an earlier pass or the given one
    used, fit = cam, None if pass_fit is None else {**pass_fit, "final": False}
    if ld is adjusted and adjusted is not None:
        # the last pass ended on its own adjustment (tied to the given camera, as the
        # final one): it is the final one
        fit = {**pass_fit, "final": True}
    elif camera_sigma and ld is not None and ld.ok and not ld.weak:
        ld2, cam2, fit2 = timed("ransac_ld", adjust_with_camera, ld, matches, camera,
                                camera_sigma, pose_prior)
        if fit2 is not None:
            ld, used, fit = ld2, cam2, {**fit2, "final": True}
    return PassResult(matches, ld, passes, {k: round(v, 6) for k, v in clock.items()},
                      camera=used, camera_fit=fit)
