"""The least-squares pruning heuristics RANSAC is compared against.

"First using all the data to derive the model parameters, then locating the
datum that is farthest from agreement with the instantiated model, assuming
that it is a gross error, deleting it, and iterating this process until either
the maximum deviation is less than some preset threshold or until there is no
longer sufficient data to proceed" (Sec. I). Fig. 1 shows it keeping a gross
error; Sec. IV.C shows the same failure for the location determination problem.

* :func:`lsq_prune_line` (:mod:`~aerial_ldp.baselines.line`) -- the line
  ``y = a + b x`` of Fig. 1.
* :func:`lsq_prune_pose`, :func:`dlt_pose` (:mod:`~aerial_ldp.baselines.pose`)
  -- the Sec. IV.C variant for the LDP.

References
----------
Fischler & Bolles (1981), Sec. I and Fig. 1; Sec. IV.C.
"""

from aerial_ldp.baselines.line import PruneIteration, lsq_prune_line
from aerial_ldp.baselines.pose import PruneResult, dlt_pose, lsq_prune_pose

__all__ = ["PruneIteration", "lsq_prune_line", "PruneResult", "lsq_prune_pose", "dlt_pose"]
