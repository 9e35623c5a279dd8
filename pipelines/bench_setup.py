"""The set-up the batch benchmarks share: a synthetic world, its landmarks and a flight over it.

The Sec. IV.E scenario (2000 x 2000 px, f = 2000 px, 4,000 ft): a strip
world just long enough for the flight, its landmark database and a straight
flight with its navigation and camera files. Each piece is kept when its file
already exists in the work directory, so a rerun with ``--out DIR`` skips
the set-up.

References
----------
Fischler & Bolles (1981), Sec. IV.E (the aerial scenario).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from aerial_ldp.camera import FEET

if TYPE_CHECKING:
    from data_synth.world import World

__all__ = ["ALTITUDE_M", "CAMERA_IV_E", "BenchFlight", "prepare_flight"]

CAMERA_IV_E = {"width": 2000, "height": 2000, "focal_px": 2000.0}
ALTITUDE_M = 4000 * FEET


@dataclass(frozen=True)
class BenchFlight:
    """A prepared flight: the world, the landmark database, the frames in
    flight order and the flight directory (``nav``, ``camera``, ``truth``)."""

    world: World
    landmarks: Path
    frames: list[Path]
    flight_dir: Path

    @property
    def nav(self) -> Path:
        return self.flight_dir / "nav.json"

    @property
    def camera(self) -> Path:
        return self.flight_dir / "camera.json"

    @property
    def truth(self) -> Path:
        return self.flight_dir / "truth.json"


def prepare_flight(root: Path, frames: int, *, overlap: float, margin_m: float,
                   landmarks: int, seed: int) -> BenchFlight:
    """World, landmarks (``landmarks.geojson``) and flight (``flight/``) under ``root``.

    Parameters
    ----------
    root : Path
        Work directory; what already exists there is reused.
    frames : int
        Frames of the flight, ``(1 - overlap) * ALTITUDE_M`` apart.
    overlap : float
        Forward overlap of consecutive frames (0..1).
    margin_m : float
        World size beyond the flight's footprints, metres (both axes).
    landmarks : int
        Landmarks selected from the world's ortho.
    seed : int
        Seed of the world and of the flight.
    """
    from aerial_ldp.camera import Camera
    from aerial_ldp.frontend import LandmarkOptions, select_landmarks
    from aerial_ldp.io.raster import read_raster
    from data_synth.flight import make_flight
    from data_synth.world import World, make_world

    spacing = (1 - overlap) * ALTITUDE_M
    width = ALTITUDE_M + spacing * (frames - 1) + margin_m
    if (root / "world" / "world.json").exists():
        world = World.load(root / "world")
    else:
        world = make_world(root / "world", size_m=(width, ALTITUDE_M + margin_m), gsd_m=0.5,
                           dem_cell_m=2.0, relief_m=80.0, seed=seed)
    db_path = root / "landmarks.geojson"
    if not db_path.exists():
        select_landmarks(read_raster(world.ortho_path, what="ortho"),
                         read_raster(world.dem_path, what="DEM"),
                         options=LandmarkOptions(count=landmarks)).save(db_path)
    flight = root / "flight"
    if not (flight / "truth.json").exists():
        make_flight(world, flight, frames=frames, altitude_m=ALTITUDE_M,
                    camera=Camera.from_dict(CAMERA_IV_E), overlap=overlap, seed=seed)
    names = [e["frame"] for e in json.loads((flight / "nav.json").read_text())["frames"]]
    return BenchFlight(world, db_path, [flight / n for n in names], flight)
