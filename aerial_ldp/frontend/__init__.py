"""The cross-correlation front end: landmark database, prediction, warping, NCC matching.

References
----------
Fischler & Bolles (1981), Sec. IV.A (the 6-tuples) and Sec. IV.E.
"""

from aerial_ldp.frontend.database import LandmarkDatabase
from aerial_ldp.frontend.flight import load_flight_inputs, match_flight_frame
from aerial_ldp.frontend.landmarks import LandmarkOptions, select_landmarks
from aerial_ldp.frontend.match import Matches, match_frame
from aerial_ldp.frontend.match_options import MatchOptions
from aerial_ldp.frontend.predict import NavPrior, Prediction, predict

__all__ = [
    "LandmarkDatabase",
    "LandmarkOptions",
    "MatchOptions",
    "Matches",
    "NavPrior",
    "Prediction",
    "load_flight_inputs",
    "match_flight_frame",
    "match_frame",
    "predict",
    "select_landmarks",
]
