"""``aerial-ldp paper sec4e``: Sec. IV.E, 25 landmarks correlated in an aerial frame, RANSAC/LD."""

from __future__ import annotations

import json

import click

from aerial_ldp.cli.options import json_opt, seed_opt


@click.command("sec4e", short_help="Sec. IV.E: one aerial frame, 25 correlated landmarks, RANSAC/LD.")
@seed_opt
@click.option("--frame-px", type=click.IntRange(min=200), default=2000, show_default=True,
              help="Frame side; below 2000 the flying height shrinks with it (same ground "
                   "resolution), for quick runs.")
@click.option("--count", type=click.IntRange(min=6), default=25, show_default=True,
              help="Landmarks correlated.")
@click.option("--gross", "n_gross", type=click.IntRange(min=0), default=5, show_default=True,
              help="Landmarks at which a gross-error source is switched on.")
@click.option("--preset", type=click.Choice(["paper", "default"]), default="paper",
              show_default=True, help="RANSAC/LD options preset.")
@click.option("--work", type=click.Path(file_okay=False), default=None,
              help="Directory for the world and database (default: a temporary one).")
@json_opt
def sec4e(seed, frame_px, count, n_gross, preset, work, as_json):
    """Sec. IV.E: one frame from 4,000 ft (6 in lens, 2000 x 2000 px), 25 landmarks.

    The correlator makes a few gross errors; RANSAC/LD recovers the pose.
    Prints the consensus story and the standard deviations beside the
    paper's, and the true errors (Fischler & Bolles 1981, Sec. IV.E).
    """
    from pipelines.paper_sec4e import PAPER_STD, format_sec4e, run_sec4e

    out = run_sec4e(seed=seed, frame_px=frame_px, count=count, n_gross=n_gross,
                    preset=preset, work=work)
    if as_json:
        click.echo(json.dumps({
            "landmarks": out.landmarks_tried,
            "matched": len(out.matches),
            "gross": int(out.gross.sum()),
            "planted": {str(k): str(v) for k, v in out.planted.items()},
            "ld": out.ld.summary(),
            "std_ft_deg": out.std_ft_deg,
            "paper_std_ft_deg": PAPER_STD,
            "true_errors_ft_deg": {k: float(v) for k, v in out.true_errors_ft_deg.items()},
        }, default=float))
    else:
        click.echo(format_sec4e(out))
    if not out.ld.ok:
        raise click.ClickException(f"RANSAC/LD failed: {out.ld.reason}")
