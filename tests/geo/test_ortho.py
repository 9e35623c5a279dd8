import numpy as np
import pytest
from affine import Affine
from pyproj import CRS

from aerial_ldp.camera import Camera, Pose, rotation_from_heading_pitch_roll
from aerial_ldp.errors import InputError
from aerial_ldp.geo.dem import Dem
from aerial_ldp.geo.footprint import footprint
from aerial_ldp.geo.frame import LocalFrame
from aerial_ldp.geo.ortho import ortho_grid, orthorectify

ORIGIN = np.array([570000.0, 4145000.0, 30.0])


DISTORTED = Camera.from_colmap("OPENCV", 320, 240, [300.0, 302.0, 161.0, 119.0, -0.15, 0.05,
                                                   1e-3, -1e-3])


def _setup(cam=None):
    x = np.arange(300)
    dem = Dem(30 + 20 * np.sin(x / 20.0)[None, :] * np.ones((300, 1)),
              Affine(10, 0, ORIGIN[0] - 1500, 0, -10, ORIGIN[1] + 1500), CRS.from_epsg(32610))
    frame = LocalFrame("EPSG:32610", ORIGIN)
    cam = Camera(320, 240, 300.0) if cam is None else cam
    pose = Pose.from_center(rotation_from_heading_pitch_roll(np.radians([20, 3, -2])),
                            [30, 10, 1100.0])
    img = (np.random.default_rng(2).random((240, 320)) * 255).astype(np.uint8)
    return dem, frame, cam, pose, img


@pytest.mark.parametrize("distorted", [False, True])
def test_ortho_cells_sample_the_frame_where_the_ground_projects(distorted):
    # with a distorted lens the ortho follows the real (distorted) rays
    dem, frame, cam, pose, img = _setup(DISTORTED if distorted else None)
    fp = footprint(cam, pose, dem, frame)
    xy = fp.points_crs[:, :2]
    o = orthorectify(img.astype(np.float32), cam, pose, dem, frame,
                     (*xy.min(0), *xy.max(0)), 4.0)
    assert o.valid.mean() > 0.5
    rows, cols = np.nonzero(o.valid)
    pick = np.random.default_rng(0).choice(len(rows), 200, replace=False)
    i, j = rows[pick], cols[pick]
    x = o.transform.c + (j + 0.5) * o.gsd
    y = o.transform.f - (i + 0.5) * o.gsd
    h = dem.height(x, y)
    uv = cam.project(frame.enu_from_crs(np.column_stack([x, y, h])), pose)
    # bilinear sample of the frame at uv (centre of pixel (0, 0) at 0.5)
    from scipy.ndimage import map_coordinates

    want = map_coordinates(img.astype(float), [uv[:, 1] - 0.5, uv[:, 0] - 0.5], order=1,
                           mode="nearest")
    inside = (uv[:, 0] > 1) & (uv[:, 0] < cam.width - 1) & (uv[:, 1] > 1) & (uv[:, 1] < cam.height - 1)
    assert np.max(np.abs(o.image[i, j][inside] - want[inside])) < 1.0


def test_ortho_outside_the_footprint_is_invalid_and_zero():
    dem, frame, cam, pose, img = _setup()
    c = frame.crs_from_enu(pose.center)[0]
    o = orthorectify(img, cam, pose, dem, frame, (c[0] - 1200, c[1] - 1200, c[0] + 1200, c[1] + 1200), 10.0)
    assert not o.valid[0, 0] and o.image[0, 0] == 0
    assert o.valid[o.valid.shape[0] // 2, o.valid.shape[1] // 2]


def test_ortho_grid_snaps_to_the_cell_size():
    tr, rows, cols = ortho_grid((101.0, 203.0, 150.5, 260.2), 2.0)
    assert tr.c == 100.0 and tr.f == 262.0 and cols == 26 and rows == 30


def test_ortho_rejects_an_image_of_the_wrong_size():
    dem, frame, cam, pose, img = _setup()
    with pytest.raises(InputError, match="`image`"):
        orthorectify(img[:-1], cam, pose, dem, frame, (0, 0, 1, 1), 1.0)


def test_ortho_block_maps_are_within_a_hundredth_of_a_pixel_of_the_exact_projection():
    # between nodes the maps interpolate CRS -> ENU bilinearly; every cell's exact
    # projection (pyproj per cell, DEM height per cell) is the reference
    from aerial_ldp.geo import ortho as mod

    dem, frame, _, pose, _ = _setup()
    cam = Camera(2000, 2000, 2000.0)
    fp = footprint(cam, pose, dem, frame)
    xy = fp.points_crs[:, :2]
    tr, rows, cols = ortho_grid((*xy.min(0), *xy.max(0)), 0.6)
    maps = []
    real = mod._Maps.block

    def spy(self, r0, c0, nr, nc):
        got = real(self, r0, c0, nr, nc)
        maps.append((r0, c0, *got))
        return got

    mod._Maps.block = spy
    try:
        list(mod.ortho_blocks(np.zeros((2000, 2000), np.uint8), cam, pose, dem, frame, tr, rows,
                              cols))
    finally:
        mod._Maps.block = real
    worst = 0.0
    for r0, c0, u, v, valid, _ in maps[::3]:
        nr, nc = u.shape
        jj, ii = np.meshgrid(np.arange(nc), np.arange(nr))
        x = tr.c + (c0 + jj + 0.5) * tr.a
        y = tr.f - (r0 + ii + 0.5) * tr.a
        uv = cam.project(frame.enu_from_crs(np.column_stack([x.ravel(), y.ravel(),
                                                             dem.height(x, y).ravel()])), pose)
        # the maps clamp the cells within half a pixel of the edge to the edge pixel's centre
        ex = np.clip(uv[:, 0] - 0.5, 0, cam.width - 1)
        ey = np.clip(uv[:, 1] - 0.5, 0, cam.height - 1)
        err = np.hypot(u.ravel() - ex, v.ravel() - ey)[valid.ravel()]
        worst = max(worst, float(err.max(initial=0.0)))
    assert 0 < worst < 0.01


@pytest.mark.parametrize("distorted", [False, True])
def test_ortho_is_the_frame_sampled_at_the_exact_projection_up_to_its_edge_pixels(distorted):
    # every cell against cv2.remap of the frame at the cell's exact per-cell projection with
    # BORDER_REPLICATE, 0 where the frame does not see it: the cells within half a pixel of
    # the frame's edge (sampled from the edge pixel) and the zeros off the frame included
    import cv2

    dem, frame, cam, pose, _ = _setup(DISTORTED if distorted else None)
    jj, ii = np.meshgrid(np.arange(cam.width), np.arange(cam.height))
    img = np.dstack([100 + 80 * np.sin(jj / 23.0 + k) * np.cos(ii / 31.0) for k in range(3)])
    img = np.rint(img).astype(np.uint8)
    fp = footprint(cam, pose, dem, frame)
    xy = fp.points_crs[:, :2]
    o = orthorectify(img, cam, pose, dem, frame, (*xy.min(0) - 40, *xy.max(0) + 40), 2.0)
    rows, cols = o.valid.shape
    j, i = np.meshgrid(np.arange(cols), np.arange(rows))
    x = o.transform.c + (j.ravel() + 0.5) * o.gsd
    y = o.transform.f - (i.ravel() + 0.5) * o.gsd
    uv = cam.project(frame.enu_from_crs(np.column_stack([x, y, dem.height(x, y)])), pose)
    u = (uv[:, 0] - 0.5).reshape(rows, cols).astype(np.float32)
    v = (uv[:, 1] - 0.5).reshape(rows, cols).astype(np.float32)
    seen = (u >= -0.5) & (u <= cam.width - 0.5) & (v >= -0.5) & (v <= cam.height - 0.5)
    want = cv2.remap(img, u, v, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    want[~seen] = 0
    edge = seen & ((u < 0) | (v < 0) | (u > cam.width - 1) | (v > cam.height - 1))
    assert edge.sum() > 20 and (~seen).sum() > 100
    # seen or not differs only where the exact projection is within 0.01 px of the frame's border
    margin = np.minimum.reduce([u + 0.5, v + 0.5, cam.width - 0.5 - u, cam.height - 0.5 - v])
    differ = o.valid != seen
    assert differ.sum() < 10 and np.all(np.abs(margin[differ]) < 0.01)
    same = ~differ
    assert np.abs(o.image[same].astype(int) - want[same]).max() <= 1
    assert np.abs(o.image[edge & same].astype(int) - want[edge & same]).max() <= 1
    assert not o.image[~o.valid].any()
