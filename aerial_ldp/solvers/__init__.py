"""Closed-form location-determination solvers (Sec. III, App. A, App. B).

Contract (``cam_from_world`` poses, x_cam = R X + t; bearings are unit rays in
the camera frame, x right, y down, z forward; see docs/solvers.md)::

    p3p_quartic(Rab, Rac, Rbc, cos_ab, cos_ac, cos_bc) -> (5,) G4..G0      A19-A23
    p3p_legs(Rab, Rac, Rbc, cos_ab, cos_ac, cos_bc)    -> (k, 3) legs a, b, c
    p3p(bearings (3,3), points_world (3,3))            -> Solutions[Pose] (<= 4)
    p3p_batch(bearings (K,3,3), points_world (K,3,3))  -> (R (M,3,3), t (M,3),
                                                          triple_index (M,))
    p3p_iterative(bearings (3,3), points_world (3,3))  -> Solutions[Pose]  A.3
    p3p_iterative_batch(bearings (K,3,3), points_world (K,3,3)) -> as p3p_batch
    p4p(bearings (4,3), points_world (4,3))            -> Solutions[Pose]  Sec. III
    p4p_planar(image_xy (4,2), object_xy (4,2), focal) -> (3,) centre      App. B
    dlt(pixels (N,2), points_world (N,3), camera)      -> Pose, N >= 6      P6P

Bad input raises ValueError (InputError) naming the argument; a degenerate
configuration gives an empty result (``Solutions([])``, ``NoSolution``) whose
``reason`` says why.
"""

from aerial_ldp.solvers._checks import NoSolution, Solutions
from aerial_ldp.solvers.p3p import P3PBatch, p3p, p3p_batch, p3p_legs, p3p_quartic
from aerial_ldp.solvers.p3p_iterative import p3p_iterative, p3p_iterative_batch
from aerial_ldp.solvers.p4p import common_solutions, p4p
from aerial_ldp.solvers.p4p_planar import p4p_planar, p4p_planar_steps
from aerial_ldp.solvers.dlt import dlt, p6p_paper

__all__ = [
    "NoSolution", "Solutions", "P3PBatch",
    "p3p_quartic", "p3p_legs", "p3p", "p3p_batch", "p3p_iterative", "p3p_iterative_batch",
    "p4p", "common_solutions", "p4p_planar", "p4p_planar_steps", "dlt", "p6p_paper",
]
# resection (least-squares collinearity) is added below by its own module:
from aerial_ldp.solvers.resection import ResectionResult, pose_std, resection  # noqa: E402

__all__ += ["ResectionResult", "resection", "pose_std"]
