"""``aerial-ldp synth``: synthetic worlds and flights.

Plugged into ``aerial-ldp`` through the entry-point group ``aerial_ldp.plugins``
(pyproject.toml), as a third party's command would be.

::

    aerial-ldp synth world OUT [--ortho F.tif] [--dem F.tif] [--seed S]
    aerial-ldp synth flight WORLD OUT [--frames N] [--altitude-ft 4000] [--lens-in 6]
                                      [--oblique-deg D] [--seed S]

More options (sizes, effects, gross-error switches) are listed by ``--help``;
docs/data_synth.md describes the files written.
"""

from __future__ import annotations

import time

import click

from aerial_ldp.cli.options import out_dir_arg, seed_opt
from aerial_ldp.errors import AerialLDPError

FT = 0.3048


@click.group()
def synth() -> None:
    """Synthetic aerial worlds (DEM + ortho GeoTIFFs) and rendered flights."""


@synth.command()
@out_dir_arg
@click.option("--ortho", type=click.Path(exists=True, dir_okay=False),
              help="Your own georeferenced ortho (any CRS GDAL reads) instead of a procedural one.")
@click.option("--dem", type=click.Path(exists=True, dir_okay=False),
              help="Heights (m, ellipsoidal) for --ortho; default flat at --height-m.")
@click.option("--height-m", type=float, default=0.0, show_default=True,
              help="Ground height of an --ortho world without --dem.")
@click.option("--size-m", type=(float, float), default=(4500.0, 2000.0), show_default=True,
              help="Procedural world extent east-west, north-south (m).")
@click.option("--gsd-m", type=float, default=0.5, show_default=True, help="Ortho pixel (m).")
@click.option("--dem-cell-m", type=float, default=2.0, show_default=True, help="DEM cell (m).")
@click.option("--relief-m", type=float, default=150.0, show_default=True,
              help="Terrain height range (m).")
@click.option("--center", type=(float, float), default=(570000.0, 4145000.0), show_default=True,
              help="World centre in --crs.")
@click.option("--crs", default="EPSG:32610", show_default=True, help="Projected CRS (metres).")
@seed_opt
def world(out, ortho, dem, height_m, size_m, gsd_m, dem_cell_m, relief_m, center, crs, seed):
    """Make a world directory OUT (world.json, ortho.tif, dem.tif)."""
    from data_synth.world import make_world, world_from_ortho

    t0 = time.perf_counter()
    try:
        if ortho:
            w = world_from_ortho(out, ortho, dem, height_m=height_m)
        else:
            if dem:
                raise click.UsageError("--dem needs --ortho")
            w = make_world(out, size_m=size_m, gsd_m=gsd_m, dem_cell_m=dem_cell_m,
                           relief_m=relief_m, center=center, crs=crs, seed=seed)
    except (AerialLDPError, ValueError, OSError) as error:
        raise click.ClickException(str(error)) from error
    l, b, r, t = w.bounds
    click.echo(f"world {out}: {w.crs}, {r - l:.0f} x {t - b:.0f} m, ortho {w.ortho.shape[1]} x "
               f"{w.ortho.shape[0]} px at {w.gsd_m:g} m, DEM {w.dem.shape[1]} x {w.dem.shape[0]} "
               f"at {w.dem_cell_m:g} m, heights {w.dem.min():.1f}..{w.dem.max():.1f} m "
               f"({time.perf_counter() - t0:.1f} s)")


@synth.command()
@click.argument("world_dir", metavar="WORLD", type=click.Path(exists=True, file_okay=False))
@out_dir_arg
@click.option("--frames", type=int, default=6, show_default=True, help="Frames along the line.")
@click.option("--altitude-ft", type=float, default=4000.0, show_default=True,
              help="Flying height above the scene origin (ft).")
@click.option("--lens-in", type=float, default=6.0, show_default=True, help="Focal length (in).")
@click.option("--oblique-deg", type=float, default=0.0, show_default=True,
              help="Tilt of the optical axis off nadir, to the right of the track.")
@click.option("--size-px", type=int, default=2000, show_default=True, help="Square frame size.")
@click.option("--pixel-um", type=float, default=76.2, show_default=True, help="Pixel pitch (um).")
@click.option("--camera", "camera_file", type=click.Path(exists=True, dir_okay=False), default=None,
              help="Render through this camera file's lens instead (any --camera format of "
                   "georef, e.g. a COLMAP OPENCV or RADIAL model); overrides --lens-in, "
                   "--size-px, --pixel-um.")
@click.option("--overlap", type=float, default=0.6, show_default=True, help="Forward overlap.")
@click.option("--heading-deg", type=float, default=None, help="Track heading (default: along the world).")
@click.option("--effects", type=click.Choice(["clean", "realistic"]), default="realistic",
              show_default=True, help="Sensor/scene effects preset.")
@click.option("--built-over", type=int, default=0, show_default=True,
              help="Sites where a new building now stands.")
@click.option("--removed", type=int, default=0, show_default=True, help="Sites wiped flat.")
@click.option("--decoys", type=int, default=0, show_default=True, help="Copied (repeated) patches.")
@click.option("--clouds", type=int, default=0, show_default=True, help="Clouds per frame.")
@click.option("--landmarks", "landmarks_path", type=click.Path(exists=True, dir_okay=False),
              help="A landmark database (GeoJSON); gross errors are planted at its landmarks.")
@click.option("--nav-sigma-m", type=float, default=20.0, show_default=True,
              help="Prior position error (1 sigma, m).")
@click.option("--nav-sigma-deg", type=float, default=2.0, show_default=True,
              help="Prior attitude error (1 sigma, deg).")
@seed_opt
def flight(world_dir, out, frames, altitude_ft, lens_in, oblique_deg, size_px, pixel_um,
           camera_file, overlap, heading_deg, effects, built_over, removed, decoys, clouds, landmarks_path,
           nav_sigma_m, nav_sigma_deg, seed):
    """Render a flight line over WORLD into OUT (frames, camera/nav/truth JSON)."""
    from aerial_ldp.camera import INCH, Camera
    from data_synth.effects import Effects
    from data_synth.flight import make_flight
    from data_synth.world import World

    t0 = time.perf_counter()
    try:
        w = World.load(world_dir)
        if camera_file is not None:
            from aerial_ldp.io.camera_file import read_camera

            camera = read_camera(camera_file)
        else:
            camera = Camera.from_lens(size_px, size_px, focal_mm=lens_in * INCH * 1000.0,
                                      pixel_pitch_um=pixel_um)
        fx = Effects() if effects == "clean" else Effects.realistic()
        gross = {"built_over": built_over, "removed": removed, "decoys": decoys, "clouds": clouds}
        landmarks = None
        if landmarks_path:
            from aerial_ldp.frontend.database import LandmarkDatabase

            landmarks = LandmarkDatabase.load(landmarks_path, crs=w.crs).xyz
        fl = make_flight(w, out, frames=frames, altitude_m=altitude_ft * FT, camera=camera,
                         oblique_deg=oblique_deg, overlap=overlap, heading_deg=heading_deg,
                         nav_sigma_m=nav_sigma_m, nav_sigma_deg=nav_sigma_deg, gross=gross,
                         effects=fx, landmarks=landmarks, seed=seed)
    except (AerialLDPError, ValueError, OSError) as error:
        raise click.ClickException(str(error)) from error
    n_events = len(fl.truth["events"])
    click.echo(f"flight {out}: {len(fl.names)} frames {camera.width} x {camera.height} px "
               f"{camera.model}, f = {camera.focal_px:g} px, {altitude_ft:g} ft, heading {fl.truth['heading_deg']:.0f} "
               f"deg, {n_events} gross-error events ({time.perf_counter() - t0:.1f} s)")
