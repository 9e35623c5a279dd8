"""The paper's ambiguity figures (Sec. III, Figs. 5-7) as concrete coordinates.

Each figure is a :class:`PaperFigure`: control points, the bearings seen from
the true centre, and *every* pose that explains those bearings, built by the
figure's own geometric argument with scipy (``Rotation``), independently of
the solvers that the tests then run on it.

* Fig. 5 -- P3P with four solutions: equilateral base ABC of side 2 sqrt(3),
  legs 4, every face angle alpha with cos(alpha) = 5/8 (App. A.2's example).
  The other three solutions turn L about BC, CA or AB until that vertex's
  leg is 1 (the law of cosines allows 4 or 1).
* Fig. 6 -- P4P with two solutions for four points in general position:
  B and C on the X axis, A and D in the plane X = 0 with L. Turning the
  base about BC by beta moves A along its leg to A' exactly when
  ``h / r = cos(beta / 2)`` (h: distance of the leg's line from P, the foot
  on BC; r = |PA|); choosing D on a second leg with the same ratio (and on
  the same side of P) moves D to D' on its leg by the same beta. The angle
  ALD between the two legs is alpha with cos(alpha) = 119/169.
* Fig. 7 -- P5P with two solutions: a fifth point E on a third leg with the
  same ratio. No four of A..E are coplanar.

References
----------
Fischler & Bolles (1981), Sec. III, Figs. 5, 6, 7; App. A.2.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from aerial_ldp.camera import Pose

__all__ = ["PaperFigure", "fig5", "fig6", "fig7", "APPENDIX_A_PRINTED", "APPENDIX_B_PRINTED",
           "APPENDIX_B_CENTRE", "appendix_b_unrounded_images"]

# cam_from_world of a camera looking straight down (x east, y south, z down)
_NADIR = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])


@dataclass(frozen=True)
class PaperFigure:
    """A configuration with several exact solutions.

    Attributes
    ----------
    name : str
    points_world : (n, 3) array
    bearings : (n, 3) array
        Unit rays from the true centre, camera frame.
    solutions : list of Pose
        Every pose that reproduces the bearings (the first is the true one).
    labels : str
        One letter per control point.
    """

    name: str
    points_world: np.ndarray
    bearings: np.ndarray
    solutions: list = field(default_factory=list)
    labels: str = "ABC"
    note: str = ""

    @property
    def legs(self) -> np.ndarray:
        """(n_solutions, n) distances from each solution's centre to the points."""
        return np.array([np.linalg.norm(self.points_world - p.center, axis=1)
                         for p in self.solutions])


def _bearings(pose: Pose, X) -> np.ndarray:
    x = pose.transform(X)
    return x / np.linalg.norm(x, axis=1, keepdims=True)


def _pose_seeing(X, L, bearings) -> Pose:
    """The rotation at centre L that turns the rays to X into ``bearings``."""
    rays = (X - L) / np.linalg.norm(X - L, axis=1, keepdims=True)
    rot, _ = Rotation.align_vectors(bearings, rays)   # bearings = R rays
    return Pose.from_center(rot.as_matrix(), L)


def fig5() -> PaperFigure:
    """Fig. 5 / App. A.2: P3P with four solutions (legs 4,4,4; 1,4,4; 4,1,4; 4,4,1)."""
    ang = np.deg2rad([0.0, 120.0, 240.0])
    X = np.column_stack([2 * np.cos(ang), 2 * np.sin(ang), np.zeros(3)])  # side 2 sqrt(3)
    L = np.array([0.0, 0.0, 2 * np.sqrt(3)])                              # legs 4
    true = Pose.from_center(_NADIR, L)
    f = _bearings(true, X)
    solutions = [true]
    for i in range(3):                       # turn L about the edge opposite vertex i
        j, k = (i + 1) % 3, (i + 2) % 3
        axis = (X[k] - X[j]) / np.linalg.norm(X[k] - X[j])

        def turned(theta, j=j, axis=axis):
            return X[j] + Rotation.from_rotvec(theta * axis).apply(L - X[j])

        def gap(th, i=i, turned=turned):
            return np.linalg.norm(turned(th) - X[i]) - 1.0

        # |L'A| falls from 4 to sqrt(13) - 3 as L turns by atan(2 sqrt(3)) = 1.29
        # rad towards A (L - M makes that angle with MA, M the midpoint of BC)
        sense = 1.0 if gap(1e-3) < gap(-1e-3) else -1.0
        theta = brentq(gap, 0.0, sense * np.arctan(2 * np.sqrt(3)), xtol=1e-15)
        solutions.append(_pose_seeing(X, turned(theta), f))
    return PaperFigure("Fig. 5", X, f, solutions, "ABC",
                       "equilateral base 2 sqrt(3), legs 4, cos(alpha) = 5/8")


def _fig67(phis_deg, labels, name, note) -> PaperFigure:
    H, w = 10.0, 3.0
    beta = np.deg2rad(60.0)
    # legs in the plane X = 0 from L = (0, 0, H), at angle phi from the
    # downward vertical, all passing P = origin on the same side
    pts = []
    for phi in np.deg2rad(phis_deg):
        h = H * np.sin(phi)                          # distance of the line from P
        r = h / np.cos(beta / 2)                     # |PA| so that the chord subtends beta
        s = H * np.cos(phi) - np.sqrt(r * r - h * h)  # nearer intersection with the circle
        pts.append([0.0, s * np.sin(phi), H - s * np.cos(phi)])
    A = np.array(pts[0])
    others = np.array(pts[1:])
    B, C = np.array([-w, 0.0, 0.0]), np.array([w, 0.0, 0.0])
    X = np.vstack([A, B, C, others])
    true = Pose.from_center(_NADIR, np.array([0.0, 0.0, H]))
    f = _bearings(true, X)
    # turning the base about BC (the X axis) by beta puts every point on its leg;
    # the turn's sense takes the nearer intersection to the farther one
    turn = Rotation.from_rotvec([-beta, 0.0, 0.0]).as_matrix()
    second = Pose(true.R @ turn, true.t)   # x_cam = R (turn X) + t
    return PaperFigure(name, X, f, [true, second], labels, note)


def fig6() -> PaperFigure:
    """Fig. 6: P4P with two solutions (A, B, C, D in general position)."""
    alpha = np.rad2deg(np.arccos(119.0 / 169.0))
    return _fig67([5.0, 5.0 + alpha], "ABCD", "Fig. 6",
                  "angle ALD = alpha, cos(alpha) = 119/169; base turned 60 deg about BC")


def fig7() -> PaperFigure:
    """Fig. 7: P5P with two solutions (A, B, C, D, E, no four coplanar)."""
    alpha = np.rad2deg(np.arccos(119.0 / 169.0))
    return _fig67([5.0, 5.0 + alpha, 30.0], "ABCDE", "Fig. 7",
                  "Fig. 6 plus E on a third leg with the same h/r; base turned 60 deg about BC")


# --- App. A.2 and App. B.5: the worked examples, as printed ---------------

APPENDIX_A_PRINTED = {
    "Rab": 2 * np.sqrt(3), "Rac": 2 * np.sqrt(3), "Rbc": 2 * np.sqrt(3),
    "cos": 20 / 32,
    "coefficients": [-0.5625, 3.515625, -5.90625, 3.515625, -0.5625],
    "roots": [1.0, 1.0, 4.0, 0.25],
    # Root, a, b, y, c
    "table": [(1, 4, 4, 1, 4), (1, 4, 4, 0.25, 1), (4, 1, 4, 4, 4), (0.25, 4, 1, 1, 4)],
}

APPENDIX_B_PRINTED = {
    "f": 0.3048,
    "P": [(-0.071263, 0.029665), (-0.053033, -0.006379),
          (-0.014063, 0.061579), (0.080120, -0.030305)],
    "Q": [(-30.0, 80.0), (-100.0, -20.0), (140.0, 50.0), (-40.0, -240.0)],
    "T'": [[0.000212, 0.000236, 0.000925], [-0.000368, 0.000137, 0.000534],
           [-0.025404, 0.021650, 0.843879]],
    "inv(T)'": [[1117.14, -2038.86, 0.0], [3371.56, 2302.22, -5.14991],
                [-51.0636, -120.442, 1.31713]],
    "VLI": [0.0, -5.14991, 1.31713],
    "DI": 0.255758,
    "tilt": 0.872665,
    "VLO": [0.000925, 0.000534, 0.843880],
    "PPO": [-51.0636, -120.442, 1.31713],
    "DO": 711.196,
    "pan": -0.523599,
    "XSGN": -1, "YSGN": -1,
    "DCP": 544.8081,
    "XCP": -400.202, "YCP": -300.117, "ZCP": 350.196,
}

# A camera that the example describes: tilt 50 deg, pan -30 deg (B8), image x
# axis parallel to the vanishing line (VLI[0] = 0), and a centre that rounds
# to the printed CP, chosen within that rounding so that every derived
# quantity rounds to its printed value. Its images of Q differ from the
# printed P by at most 9.3e-7 m (the printed P are rounded to 1e-6 m).
APPENDIX_B_CENTRE = np.array([-400.2022024, -300.1166076, 350.1958919])


def appendix_b_unrounded_images() -> np.ndarray:
    """(4, 2) image-plane points of App. B.5's control points, not rounded.

    Seen from :data:`APPENDIX_B_CENTRE` with the optical axis 50 deg from the
    vertical, heading 30 deg from +X towards +Y (pan -30 deg in B8's sign),
    the image x axis horizontal; f = 0.3048 m, origin at the principal point.
    """
    tilt, heading = np.deg2rad(50.0), np.deg2rad(30.0)
    axis = np.array([np.sin(tilt) * np.cos(heading), np.sin(tilt) * np.sin(heading), -np.cos(tilt)])
    up = np.array([np.cos(tilt) * np.cos(heading), np.cos(tilt) * np.sin(heading), np.sin(tilt)])
    right = np.cross(axis, up)
    Q = np.column_stack([np.array(APPENDIX_B_PRINTED["Q"]), np.zeros(4)])
    V = Q - APPENDIX_B_CENTRE
    f = APPENDIX_B_PRINTED["f"]
    return np.column_stack([f * V @ right / (V @ axis), f * V @ up / (V @ axis)])
