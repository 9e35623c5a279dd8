"""Sec. IV.E: a "real" location determination problem, from pixels to pose.

"Cross correlation was used to locate 25 landmarks in an aerial image taken
from approximately 4,000 ft with a 6 in. lens ... 2,000 x 2,000 pixels ...
Three gross errors were made by the correlation feature detector. When RANSAC
was applied to this problem, it located a consensus set of 17 on the first
triple selected and then extended that set to include all 22 good
correspondences after the initial least-squares fit."

Here: a procedural world (``data_synth.make_world``), its landmark database
(:func:`aerial_ldp.frontend.select_landmarks`), one frame rendered exactly
from 4,000 ft with the 6 in lens on 2000 x 2000 px, with gross-error sources
switched on at some landmarks (``data_synth``: terrain changed, cloud, decoy)
so that the correlator errs (it reports its best peak, as the paper's did:
no ambiguity rejection); a navigation prior with GPS/INS-like errors; 25
landmarks predicted in the frame, spread over it; the front end
(:func:`aerial_ldp.frontend.match_frame`) makes the 6-tuples; RANSAC/LD
(:func:`aerial_ldp.locate`) recovers the pose. Truth is used only afterwards,
to count the gross errors and the true pose errors.

``frame_px`` < 2000 shrinks the frame and the flying height together (same
ground resolution) for quick runs and tests.

References
----------
Fischler & Bolles (1981), Sec. IV.E.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from aerial_ldp.camera import FEET, INCH, Camera, Pose, heading_pitch_roll, rotation_from_heading_pitch_roll
from aerial_ldp.frontend import (LandmarkDatabase, LandmarkOptions, Matches, MatchOptions,
                                 NavPrior, match_frame, select_landmarks)
from aerial_ldp.io.raster import read_raster, to_gray
from aerial_ldp.ld import LDResult, locate

__all__ = ["PAPER_STD", "Sec4eOutcome", "run_sec4e", "format_sec4e", "pick_landmarks"]

# Sec. IV.E's final standard deviations: feet and degrees.
PAPER_STD = {"X": 0.1, "Y": 6.4, "Z": 2.1, "heading": 0.01, "pitch": 0.10, "roll": 0.12}
GROSS_PX = 3.0  # a match this far from the truth counts as a gross error (scoring only)


@dataclass
class Sec4eOutcome:
    camera: Camera
    truth: Pose
    prior: NavPrior
    matches: Matches
    ld: LDResult
    gross: np.ndarray  # (M,) bool, truth-scored (after the fact)
    errors_px: np.ndarray  # (M,) match errors against the truth projection
    planted: dict = field(default_factory=dict)  # gross-error sources switched on
    landmarks_tried: int = 0

    @property
    def std_ft_deg(self) -> dict:
        s = self.ld.std or {}
        out = {k: s[k] / FEET for k in ("X", "Y", "Z") if k in s}
        out.update({k: float(np.degrees(s[k])) for k in ("heading", "pitch", "roll") if k in s})
        return out

    @property
    def true_errors_ft_deg(self) -> dict:
        if not self.ld.ok:
            return {}
        d = (self.ld.pose.center - self.truth.center) / FEET
        a = heading_pitch_roll(self.ld.pose) - heading_pitch_roll(self.truth)
        a = np.degrees((a + np.pi) % (2 * np.pi) - np.pi)
        return {"X": d[0], "Y": d[1], "Z": d[2], "heading": a[0], "pitch": a[1], "roll": a[2]}


def pick_landmarks(db: LandmarkDatabase, frame, camera: Camera, prior: NavPrior, count: int,
                   margin_px: float | None = None) -> LandmarkDatabase:
    """``count`` landmarks the prior predicts in the frame, spread over a grid.

    Uses only the prior (no truth): a g x g grid over the image, the most
    unique landmark of each cell first, then the next of each cell.
    """
    if margin_px is None:
        margin_px = 0.05 * min(camera.width, camera.height) + 20
    uv = camera.project(db.points_enu(frame), prior.pose)
    inside = np.flatnonzero(camera.contains(uv, margin=margin_px))
    g = max(1, int(np.ceil(np.sqrt(count))))
    cell = (np.minimum((uv[inside, 1] * g // camera.height), g - 1) * g
            + np.minimum((uv[inside, 0] * g // camera.width), g - 1)).astype(int)
    order = np.lexsort((-db.uniqueness[inside], cell))
    first = np.r_[0, np.flatnonzero(np.diff(cell[order])) + 1]
    rank = np.arange(len(order)) - np.repeat(first, np.diff(np.r_[first, len(order)]))
    ranked = order[np.lexsort((-db.uniqueness[inside][order], rank))]
    return db.subset(np.sort(inside[ranked[:count]]))


# The correlator of Sec. IV.E reports its best peak if it correlates at all (NCC >= 0.5):
# every landmark searched on its own over its full window (no guidance), no ambiguity
# rejection,
# so repeated structure and changed terrain become gross errors for RANSAC/LD.
PAPER_CORRELATOR = MatchOptions(similarity="ncc", max_ambiguity=1.0, guide_anchors=0)


def plant_gross_sources(world, db: LandmarkDatabase, n_gross: int, sources, rng):
    """Switch data_synth's gross-error sources on at ``n_gross`` of the landmarks.

    Sources cycle through ``sources`` (``built_over``, ``removed``, ``decoy``);
    returns (changed world, {landmark id: source}, events).
    """
    from data_synth.gross import GrossOptions, pick_sites, plant_at_sites

    kinds = [sources[k % len(sources)] for k in range(n_gross)]
    opts = GrossOptions(built_over=kinds.count("built_over"), removed=kinds.count("removed"),
                        decoys=kinds.count("decoy"))
    if n_gross == 0:
        return world, {}, []
    sep = 0.8 * float(np.min(np.ptp(db.xyz[:, :2], axis=0))) / max(n_gross, 1)
    sites = pick_sites(world, n_gross, rng, candidates=db.xyz[:, :2],
                       min_separation_m=min(60.0, sep))
    world, events = plant_at_sites(world, sites, opts, rng)
    planted = {}
    for e in events:
        d = np.hypot(*(db.xyz[:, :2] - np.asarray(e.site_crs)).T)
        planted[str(db.ids[int(np.argmin(d))])] = e.kind
    return world, planted, events


def run_sec4e(*, seed: int = 0, count: int = 25, frame_px: int = 2000, n_gross: int = 5,
              sources=("built_over", "decoy", "removed"), prior_sigma_m: float = 20.0,
              prior_sigma_deg: float = 2.0, preset: str = "paper", work: str | None = None,
              match_options: MatchOptions | None = None) -> Sec4eOutcome:
    """Run the Sec. IV.E experiment end to end (see the module docstring)."""
    from data_synth.render import render_frame
    from data_synth.world import make_world

    rng = np.random.default_rng(seed)
    scale = frame_px / 2000.0
    # 6 in lens on 76.2 um pixels: f = 2000 px; a smaller frame keeps the pixel
    # pitch and flies proportionally lower, so the ground resolution is the paper's
    camera = Camera.from_lens(frame_px, frame_px, focal_mm=6 * INCH * 1000 * scale,
                              pixel_pitch_um=76.2)
    altitude = 4000 * FEET * scale
    footprint = frame_px * altitude / camera.focal_px
    work_dir = Path(work or tempfile.mkdtemp(prefix="sec4e_"))
    side = float(np.ceil((footprint * 1.3 + 200) / 10) * 10)
    world = make_world(work_dir / "world", size_m=(side, side), seed=seed,
                       relief_m=min(150.0, 0.1 * altitude))
    db = select_landmarks(read_raster(world.ortho_path, what="ortho"),
                          read_raster(world.dem_path, what="DEM"),
                          options=LandmarkOptions(count=int(4 * count * (side / footprint) ** 2)))
    ground = float(np.nanmedian(world.dem))
    hpr = np.radians([rng.uniform(0, 360), rng.normal(0, 1), rng.normal(0, 1)])
    center = np.r_[rng.normal(0, 10, 2), ground - world.frame.origin[2] + altitude]
    truth = Pose.from_center(rotation_from_heading_pitch_roll(hpr), center)
    prior = NavPrior(center + rng.normal(0, prior_sigma_m, 3),
                     hpr + np.radians(rng.normal(0, prior_sigma_deg, 3)),
                     prior_sigma_m, np.radians(prior_sigma_deg))
    chosen = pick_landmarks(db, world.frame, camera, prior, count)
    # the scene changes after the database was built (as it does between survey and flight)
    changed, planted, _ = plant_gross_sources(world, chosen, n_gross, sources, rng)
    gray = to_gray(render_frame(changed, camera, truth))

    matches = match_frame(gray, camera, prior, chosen, world.frame,
                          options=match_options or PAPER_CORRELATOR)
    err = np.linalg.norm(matches.pixels - camera.project(matches.points_world, truth), axis=1)
    ld = locate(matches.points_world, matches.pixels, camera, sigma=matches.sigma_px,
                outlier_prob=0.25, confidence=0.99, rng=seed, options=preset)
    return Sec4eOutcome(camera, truth, prior, matches, ld, err > GROSS_PX, err, planted,
                        len(chosen))


def format_sec4e(o: Sec4eOutcome) -> str:
    m, ld = o.matches, o.ld
    n_good = int((~o.gross).sum())
    lines = [
        "Sec. IV.E: a \"real\" location determination problem "
        f"({o.camera.width} x {o.camera.height} px, f = {o.camera.focal_px:.0f} px, "
        f"{o.truth.center[2] / FEET:,.0f} ft above the frame origin)",
        f"landmarks tried: {o.landmarks_tried}; located by the correlator: {len(m)} "
        f"(rejected: {m.rejection_counts() or 'none'})",
        f"gross errors made by the correlator (> {GROSS_PX:g} px from the truth): "
        f"{int(o.gross.sum())}; good correspondences: {n_good}",
    ]
    if o.planted:
        hit = {k: v for k, v in o.planted.items()}
        ids = list(m.ids)
        story = ", ".join(
            f"{lid} {kind}: " + (f"{o.errors_px[ids.index(lid)]:.1f} px off" if lid in ids
                                 else "not located")
            for lid, kind in hit.items())
        lines.append(f"gross-error sources switched on: {story}")
    lines.append("paper: 25 landmarks, 3 gross errors; consensus 17 on the first triple, "
                 "22 after the least-squares fit")
    if not ld.ok:
        lines.append(f"RANSAC/LD failed: {ld.reason}")
        return "\n".join(lines)
    final = ld.consensus
    lines += [
        f"RANSAC/LD: consensus {ld.first_consensus} on the triple accepted "
        f"({ld.triples_considered} triples considered), "
        f"after the least-squares fits: {' -> '.join(str(c) for c in ld.consensus_history) or '-'}; "
        f"final {ld.num_consensus} "
        f"({int(np.sum(final & ~o.gross))} good, {int(np.sum(final & o.gross))} gross)",
        "",
        f"{'':14s} {'std (ours)':>11s} {'std (paper)':>11s} {'true error':>11s}",
    ]
    std, true = o.std_ft_deg, o.true_errors_ft_deg
    for key, unit in (("X", "ft"), ("Y", "ft"), ("Z", "ft"),
                      ("heading", "deg"), ("pitch", "deg"), ("roll", "deg")):
        lines.append(f"{key + ' (' + unit + ')':14s} {std.get(key, float('nan')):11.3f} "
                     f"{PAPER_STD[key]:11.2f} {true.get(key, float('nan')):11.3f}")
    lines.append("X, Y, Z: east, north, up of the local ENU frame; "
                 "heading/pitch/roll as docs/conventions.md")
    return "\n".join(lines)


def main(argv=None) -> None:
    import argparse

    ap = argparse.ArgumentParser(description="Sec. IV.E reproduction")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frame-px", type=int, default=2000)
    ap.add_argument("--count", type=int, default=25)
    args = ap.parse_args(argv)
    print(format_sec4e(run_sec4e(seed=args.seed, frame_px=args.frame_px, count=args.count)))


if __name__ == "__main__":
    main()
