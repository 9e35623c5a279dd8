"""The first pass for a wide prior: heading cells, several peaks per landmark.

A template warped by a prior whose heading is 10-20 deg off does not match a
frame of another date; :func:`match_candidates` searches the prior's heading
uncertainty cell by cell with the most distinctive landmarks and passes on
every verified peak, for RANSAC/LD to sort out (Sec. IV.A: many gross errors
among few good tuples). :mod:`aerial_ldp.georef.passes` runs it and confirms
its pose by a narrow pass.

References
----------
Fischler & Bolles (1981), Sec. IV.A, Sec. IV.E.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from aerial_ldp.camera import Camera
from aerial_ldp.errors import InputError
from aerial_ldp.frontend.database import LandmarkDatabase
from aerial_ldp.frontend.match import Matches, _spread_pick, match_frame
from aerial_ldp.frontend.reach import in_reach
from aerial_ldp.frontend.match_options import MatchOptions
from aerial_ldp.frontend.predict import NavPrior, predict
from aerial_ldp.geo.frame import LocalFrame

__all__ = ["match_candidates"]


def match_candidates(frame_image: np.ndarray, camera: Camera, prior: NavPrior,
                     database: LandmarkDatabase, frame: LocalFrame, *,
                     options: MatchOptions | None = None, count: int = 36, candidates: int = 3,
                     heading_step_deg: float = 8.0) -> Matches:
    """A first pass for a wide prior: the most distinctive landmarks, several peaks each.

    A template is warped by the prior's attitude; a heading error of 10-20
    deg (3 sigma of a 6 deg prior) turns it against the frame by as much, and
    neither NCC nor the orientation channels of CFOG survive that on a frame
    of another date. The prior's heading uncertainty is therefore cut into
    cells ``heading_step_deg`` wide (hypotheses ``h + k step`` out to
    ``n_sigma`` sigmas, each searched with a heading sigma of ``step /
    n_sigma``, so neighbouring cells overlap): for each, the ``count``
    landmarks of the highest uniqueness spread over the image (4 x 4 cells)
    are searched over their windows (out to ``max_search_px`` or half the
    frame's larger side, whichever is larger; CFOG when ``similarity`` is ``"auto"``,
    ``candidates`` coarse maxima verified each) and every verified peak is
    passed on as a separate correspondence (the same id and world point).
    RANSAC/LD sorts them out (Sec. IV.A): at most one peak of a landmark
    fits a pose, and a pose from this pass is only a better prior for
    matching every landmark again in narrow windows
    (:func:`aerial_ldp.georef.passes.match_and_locate`).

    Parameters
    ----------
    frame_image, camera, prior, database, frame, options
        As :func:`match_frame`.
    count : int
        Landmarks searched per heading hypothesis.
    candidates : int
        Verified peaks kept per landmark and hypothesis (``coarse_candidates``
        and ``max_peaks``).
    heading_step_deg : float
        Width of a heading cell; the template is then at most half of it
        off (4 deg by default, which CFOG and NCC tolerate; 6 deg lost a frame of another date).

    Returns
    -------
    Matches
        Pooled over the hypotheses; an id may appear several times (peaks
        of one landmark that coincide within ``exclusion_px`` across
        hypotheses are kept once, with the best score). ``stats["hypotheses"]``
        lists the heading offsets (deg) and the matches of each.

    References
    ----------
    Fischler & Bolles (1981), Sec. IV.A (gross errors left to the consensus), Sec. IV.E.
    """
    opt = options or MatchOptions()
    if int(count) < 4 or int(candidates) < 1 or not heading_step_deg > 0:
        raise InputError("`count` must be >= 4, `candidates` >= 1 and `heading_step_deg` > 0")
    X = database.points_enu(frame)
    pred = predict(X, camera, prior, n_sigma=opt.n_sigma)
    inside = in_reach(pred.pixels, pred.half_window, camera, opt)
    seen = np.flatnonzero(inside)
    pick = np.sort(seen[_spread_pick(pred.pixels[seen], database.uniqueness[seen], camera,
                                     int(count))])
    sub = database.subset(pick)
    K = int(candidates)
    # every rival peak becomes a correspondence of its own (an "ambiguous" landmark
    # passes up to K peaks): the consensus, not the correlator, decides between them
    # windows out to half the frame's larger side: a UAV frame's wide prior (20 m at
    # 100 m above ground) moves its landmarks 200-500 px, past the 400 px default cap
    reach = max(opt.max_search_px, 0.5 * max(camera.width, camera.height))
    first = replace(opt, similarity="cfog" if opt.similarity == "auto" else opt.similarity,
                    coarse_candidates=max(K, opt.coarse_candidates), max_peaks=K,
                    guide_anchors=0, max_ambiguity=1e-3, min_score=None, error_scale=None,
                    max_search_px=reach)
    if first.similarity == opt.similarity:
        first = replace(first, min_score=opt.min_score, error_scale=opt.error_scale)
    step = np.radians(float(heading_step_deg))
    s_h = float(prior.sigma_hpr_rad[0])
    n = max(0, int(np.ceil(opt.n_sigma * s_h / step - 0.5)))
    parts, hyps = [], []
    for k in range(-n, n + 1):
        cell = NavPrior(prior.center_enu, prior.hpr + np.array([k * step, 0.0, 0.0]),
                        prior.sigma_center_m,
                        np.r_[min(s_h, step / opt.n_sigma), prior.sigma_hpr_rad[1:]],
                        camera_sigma=prior.camera_sigma)
        m = match_frame(frame_image, camera, cell, sub, frame, options=first)
        parts.append(m)
        hyps.append([round(float(np.degrees(k * step)), 2), len(m)])
    return _pooled(parts, sub, opt.exclusion_px,
                   {"first_pass": True, "landmarks": len(sub), "similarity": first.similarity,
                    "hypotheses": hyps})


def _pooled(parts: list[Matches], database: LandmarkDatabase, exclusion_px: float,
            stats: dict) -> Matches:
    """One :class:`Matches` of the correspondences of several passes over ``database``;
    a landmark's peaks within ``exclusion_px`` of each other are one (the best score):
    a duplicate would count twice in a consensus."""
    cat = lambda name: np.concatenate([getattr(m, name) for m in parts])  # noqa: E731
    ids, px, score = cat("ids"), cat("pixels"), cat("score")
    order = np.lexsort((-score, ids))
    keep = np.zeros(len(ids), bool)
    for a in order:  # a few dozen rows of a first pass, not a hot path
        same = keep & (ids == ids[a])
        if not same.any() or np.min(np.max(np.abs(px[same] - px[a]), axis=1)) > exclusion_px:
            keep[a] = True
    rows = np.flatnonzero(keep)
    matched = np.isin(database.ids, ids)
    last = parts[len(parts) // 2]  # the prior's own heading: its rejection reasons
    missing = ~np.isin(last.rejected_ids, ids)
    return Matches(ids=ids[rows], points_world=cat("points_world")[rows], pixels=px[rows],
                   sigma_px=cat("sigma_px")[rows], score=score[rows],
                   control_cov_px=(cat("control_cov_px")[rows]
                                   if all(m.control_cov_px is not None for m in parts)
                                   else None),
                   ambiguity=cat("ambiguity")[rows], predicted=cat("predicted")[rows],
                   rejected_ids=last.rejected_ids[missing],
                   rejected_reasons=last.rejected_reasons[missing],
                   rejected_scores=last.rejected_scores[missing],
                   stats=dict(stats, matched_landmarks=int(matched.sum())))
