"""Synthetic LDPs of the peer grid (data_synth.ldp), with errors as claimed or twice the claim."""

from __future__ import annotations

from data_synth.ldp import make_ldp
from pipelines.bench_honest.common import Problem
from pipelines.bench_ld import VIEWS, problem_rng


def synth_problems(trials: int, seed: int, *, noise_px: float = 2.0, told=1.0,
                   sizes=(25, 100), ratios=(0.2, 0.5)) -> list[Problem]:
    """Peer-grid LDPs with ``noise_px`` on the good matches; locate is told ``told`` (px or None)."""
    out = []
    tag = "synth" if noise_px == 1.0 else f"synth{noise_px:g}x"
    for view in VIEWS:
        for n in sizes:
            for ratio in ratios:
                for trial in range(trials):
                    p = make_ldp(n, ratio, view=view, noise_px=noise_px,
                                 rng=problem_rng(seed + 7, view, n, ratio, trial))
                    out.append(Problem(f"{tag} {view} N={n} out={ratio}", p.points_world,
                                       p.pixels, told, p.camera, p.pose_true, p.is_inlier,
                                       noise_px))
    return out


def synth2x_problems(trials: int, seed: int, sizes=(25, 100), ratios=(0.2, 0.5)) -> list[Problem]:
    """2 px noise on the good matches; locate is told 1 px (the claim is half the truth)."""
    return synth_problems(trials, seed, noise_px=2.0, told=1.0, sizes=sizes, ratios=ratios)
