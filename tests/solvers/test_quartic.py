"""The compiled Ferrari quartic solver against the numpy reference (tests/solvers/_reference.py)."""

import numpy as np

from aerial_ldp.solvers import quartic
from tests.solvers._reference import a18_roots, quartic_roots


def test_kernel_quartic_roots_match_the_reference():
    rng = np.random.default_rng(12)
    G = rng.normal(size=(2000, 5))
    G[:100, 0] *= 1e-3                  # |G4| small: A18's 1/x path
    re, im = quartic.quartic_roots(G)
    ref_re, ref_im = quartic_roots(*G.T)
    np.testing.assert_allclose(re, ref_re, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(im, ref_im, rtol=1e-9, atol=1e-9)
    re, im = quartic.a18_roots(G)
    ref_re, ref_im = a18_roots(tuple(G.T))
    np.testing.assert_allclose(re, ref_re, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(im, ref_im, rtol=1e-9, atol=1e-9)
