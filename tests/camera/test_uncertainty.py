"""How well a camera is known (aerial_ldp.camera.uncertainty)."""

import numpy as np
import pytest

from aerial_ldp.camera import Camera, IntrinsicsPrior
from aerial_ldp.camera.uncertainty import perturbed, with_radial
from aerial_ldp.errors import InputError


def test_the_text_form_names_each_term_and_refuses_what_it_cannot_read():
    s = IntrinsicsPrior.from_text("focal=0.5%, pp=6.8px k1=0.1,k2=0.05,p=0.002")
    assert s == IntrinsicsPrior(0.005, 6.8, 0.1, 0.05, 0.002)
    assert IntrinsicsPrior.from_text("pp=3") == IntrinsicsPrior(principal_point_px=3.0)
    assert not IntrinsicsPrior.from_text("exact")
    for bad, said in (("focal=0.5", "in percent"), ("f=1%", "give terms as"),
                      ("k1=0.1,k1=0.2", "given twice"), ("k2=big", "is not a number"),
                      ("", "empty"), ("pp=-1", "finite number >= 0")):
        with pytest.raises(InputError, match=said):
            IntrinsicsPrior.from_text(bad)


def test_a_model_gains_the_uncertain_terms_with_the_same_projection():
    pin = Camera(640, 480, 500.0, principal_point=[321.0, 239.0])
    x = np.column_stack([np.random.default_rng(0).uniform(-0.5, 0.5, (20, 2)), np.ones(20)])
    for tangential, model in ((False, "RADIAL"), (True, "OPENCV")):
        c = with_radial(pin, tangential=tangential)
        assert c.model == model
        np.testing.assert_allclose(c.project_camera(x), pin.project_camera(x), atol=1e-9)
    radial = Camera.from_colmap("SIMPLE_RADIAL", 640, 480, [500.0, 320.0, 240.0, -0.2])
    c = with_radial(radial, tangential=True)
    assert c.model == "OPENCV" and c.params[4] == -0.2  # k kept as k1
    np.testing.assert_allclose(c.project_camera(x), radial.project_camera(x), atol=1e-9)
    moved = perturbed(c, np.array([0.01, 2.0, -1.0, 0.05, 0.02, 1e-3, -1e-3]))
    np.testing.assert_allclose(moved.params, [505.0, 505.0, 322.0, 239.0, -0.15, 0.02, 1e-3,
                                              -1e-3])


def test_the_lens_terms_move_the_corners_not_the_centre_and_focal_and_pp_move_nothing():
    cam = Camera(1368, 912, 914.0)
    uv = np.array([[684.0, 456.0], [684.0, 100.0], [20.0, 20.0]])
    k1 = IntrinsicsPrior(k1=0.1).pixel_sigma(cam, uv)
    # displacement f k1 r^3 at the corner: r = 0.91, 914 * 0.1 * 0.75 = 69 px to first order
    assert k1[0] == pytest.approx(0.0, abs=1e-9) and 2.0 < k1[1] < 10.0 and 40.0 < k1[2] < 80.0
    both = IntrinsicsPrior(k1=0.1, k2=0.1).pixel_sigma(cam, uv)
    assert np.all(both >= k1) and both[2] > k1[2]
    # a focal length or principal point error scales or shifts the image: the pose absorbs it
    np.testing.assert_array_equal(IntrinsicsPrior(0.05, 30.0).pixel_sigma(cam, uv), 0.0)


def test_radial_hypotheses_move_k1_by_multiples_of_its_sigma():
    pinhole = Camera(1368, 912, 914.0)
    got = IntrinsicsPrior(focal_rel=0.03, k1=0.1, k2=0.1).radial_hypotheses(pinhole, (-1.0, 2.0))
    assert [round(k1, 9) for k1, _ in got] == [-0.1, 0.2]
    for k1, cam in got:
        # k1 moved, nothing else: the model that holds k1 and k2, the same focal and centre
        assert cam.model == "RADIAL" and cam.params.tolist() == [914.0, 684.0, 456.0, k1, 0.0]
    radial = Camera.from_colmap("RADIAL", 1368, 912, [914.0, 684.0, 456.0, -0.2, 0.05])
    (k1, cam), = IntrinsicsPrior(k1=0.1).radial_hypotheses(radial, (0.5,))
    assert np.isclose(k1, -0.15) and np.allclose(cam.params, [914.0, 684.0, 456.0, -0.15, 0.05])
    assert IntrinsicsPrior(focal_rel=0.03, k2=0.1).radial_hypotheses(pinhole, (-1.0,)) == []
