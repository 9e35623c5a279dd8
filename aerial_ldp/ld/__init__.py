"""RANSAC/LD: location determination from error-prone landmark matches (Sec. IV.A).

``locate(points_world, pixels, camera)`` -> :class:`LDResult`; its options are
an :class:`LDOptions` or a preset name from :data:`PRESETS` (``"default"``,
``"paper"``). One concept per module:

* :mod:`~aerial_ldp.ld.locate` -- :func:`locate` and :class:`LDResult`;
* :mod:`~aerial_ldp.ld.options` -- :class:`LDOptions`, the presets, ``t``;
* :mod:`~aerial_ldp.ld.inputs` -- argument checks, the navigation prior
  (:class:`PosePrior`), the P3P solver of step (2);
* :mod:`~aerial_ldp.ld.search` -- the sampling loop, steps (1), (2), (6);
* :mod:`~aerial_ldp.ld.consensus` -- steps (3)-(4): candidate uncertainty,
  per-point error ellipses;
* :mod:`~aerial_ldp.ld.refine` -- step (5): least squares, extension, refit;
* :mod:`~aerial_ldp.ld.final` -- the answer after the search (fixed point,
  variance factor, weak poses, the prior), with :mod:`~aerial_ldp.ld.rivals`
  (a weak consensus's rival sets) and :mod:`~aerial_ldp.ld.profile` (its
  profile-likelihood region);
* :mod:`~aerial_ldp.ld.gate` -- the navigation prior as a gate on the
  candidates of a second search, when the prior refused the first's answer;
* :mod:`~aerial_ldp.ld._kernels` -- their compiled (numba) kernels.

References
----------
Fischler & Bolles (1981), Sec. IV.A.
"""

from aerial_ldp.ld.inputs import PosePrior
from aerial_ldp.ld.locate import LDResult, locate
from aerial_ldp.ld.options import PRESETS, LDOptions, consensus_threshold

__all__ = ["locate", "LDResult", "LDOptions", "PosePrior", "PRESETS", "consensus_threshold"]
