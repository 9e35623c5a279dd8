"""The one navigation reader: nav.json (any crs), geo.txt, EXIF + XMP give the same priors; bad files name the key."""

import json
import warnings

import numpy as np
import pytest
from pyproj import Transformer

from aerial_ldp.camera import heading_pitch_roll
from aerial_ldp.errors import InputError
from aerial_ldp.frontend.predict import NavPrior
from aerial_ldp.geo.frame import LocalFrame
from aerial_ldp.geo.plausibility import check_extents_overlap
from aerial_ldp.io.navigation import read_exif_nav, read_geo_txt, read_nav, read_nav_json
from data_synth.exif import dji_xmp, write_exif_jpeg
from tests.io._bad_files import assert_each_names_file_and_key
from tests.real_data import real_dir

CRS = "EPSG:32610"
FRAME = LocalFrame(CRS, np.array([570000.0, 4145000.0, 20.0]))
NAMES = ["f000", "f001", "f002"]
UTM = np.array([[569800.25, 4144900.5, 1240.0], [570000.75, 4145000.125, 1241.5],
                [570200.5, 4145100.875, 1239.25]])
HPR = np.array([[30.0, 1.5, -2.0], [31.0, -0.5, 1.0], [29.5, 2.0, 0.5]])
TO_LONLAT = Transformer.from_crs(CRS, "EPSG:4979", always_xy=True)


def _lonlat():
    return np.column_stack(TO_LONLAT.transform(*UTM.T))


def _nav_json(path, crs, xyz):
    frames = [{"frame": f"{n}.png", "center_crs": p.tolist(), "heading_deg": h[0],
               "pitch_deg": h[1], "roll_deg": h[2]} for n, p, h in zip(NAMES, xyz, HPR)]
    path.write_text(json.dumps({"crs": crs, "sigma_center_m": [20.0, 20.0, 10.0],
                                "sigma_attitude_deg": [2.0, 2.0, 2.0], "frames": frames}))
    return path


def _geo_txt(path, header, xyz):
    lines = [header] + [f"{n}.jpg {p[0]:.10f} {p[1]:.10f} {p[2]:.4f} {h[0]} {h[1]} {h[2]} 20 10"
                        for n, p, h in zip(NAMES, xyz, HPR)]
    path.write_text("\n".join(lines) + "\n")
    return path


def _csv(path, xyz, *, lonlat=False, opk=False, prj=None):
    """An Orthority-style CSV: comma separated with OPK, space separated and quoted with RPY."""
    pos = "latitude,longitude,altitude" if lonlat else "x,y,z"
    att = "omega,phi,kappa" if opk else "roll,pitch,yaw"
    rows = []
    for n, p, h in zip(NAMES, xyz, HPR):
        p = [p[1], p[0], p[2]] if lonlat else p
        a = _opk_at(p, h) if opk else [h[2], h[1], h[0]]
        rows.append([f"{n}.jpg", *map(repr, map(float, p)), *map(repr, map(float, a))])
    if opk:
        text = "\n".join([f"filename,{pos},{att}"] + [",".join(r) for r in rows])
    else:
        head = ["filename", *pos.split(","), *att.split(","), "camera"]
        text = "\n".join([" ".join(f"'{h}'" for h in head)]
                         + [" ".join(r) + " 'one camera'" for r in rows])
    path.write_text(text + "\n")
    if prj:
        path.with_suffix(".prj").write_text(prj)
    return path


def _opk_at(xyz_crs, hpr_deg):
    """Omega, phi, kappa (deg, CRS grid at the camera) of heading/pitch/roll at the camera,
    as the OPK exports compute them (:func:`aerial_ldp.geo.pose.geodetic_pose`)."""
    from aerial_ldp.camera import Pose, rotation_from_heading_pitch_roll
    from aerial_ldp.geo.pose import geodetic_pose

    R = rotation_from_heading_pitch_roll(hpr_deg, degrees=True)
    at = LocalFrame(CRS, np.asarray(xyz_crs, float))
    return np.degrees(geodetic_pose(Pose(R, np.zeros(3)), at).omega_phi_kappa)


def _jpegs(tmp_path, **kwargs):
    paths = []
    for n, p, h in zip(NAMES, _lonlat(), HPR):
        paths.append(write_exif_jpeg(tmp_path / f"{n}.jpg", np.zeros((16, 24), np.uint8), p,
                                     hpr_deg=h, **kwargs))
    return paths


def _gdal_tiffs(jpegs):
    """The frames as ``gdal_translate`` writes them: EXIF as GDAL_METADATA items, XMP kept."""
    import rasterio.shutil
    from rasterio.errors import NotGeoreferencedWarning

    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NotGeoreferencedWarning)
        for p in jpegs:
            rasterio.shutil.copy(p, p.with_suffix(".tif"), driver="GTiff")
            out.append(p.with_suffix(".tif"))
    return out


def _centres(table):
    e = table.entries(CRS, sigma_xy_m=20.0, sigma_z_m=10.0, sigma_hpr_deg=2.0)
    assert list(e) == NAMES
    priors = [NavPrior.from_nav(e[n], FRAME) for n in NAMES]
    return (np.array([p.center_enu for p in priors]), np.degrees([p.hpr for p in priors]))


def test_nav_every_source_gives_the_same_priors(tmp_path):
    expect_c = FRAME.enu_from_crs(UTM)
    tables = {
        "nav.json utm": read_nav_json(_nav_json(tmp_path / "utm.json", CRS, UTM)),
        "nav.json lon/lat": read_nav_json(_nav_json(tmp_path / "ll.json", "EPSG:4979",
                                                    _lonlat())),
        "geo.txt utm": read_geo_txt(_geo_txt(tmp_path / "geo.txt", "EPSG:32610", UTM)),
        "geo.txt WGS84 UTM": read_geo_txt(_geo_txt(tmp_path / "geo2.txt", "WGS84 UTM 10N", UTM)),
        "geo.txt lon/lat": read_geo_txt(_geo_txt(tmp_path / "geo3.txt", "EPSG:4326", _lonlat())),
        "exif": read_exif_nav(_jpegs(tmp_path)),
        "exif of GDAL TIFFs": read_exif_nav(_gdal_tiffs(_jpegs(tmp_path))),
        "csv x, y, z, omega, phi, kappa (.prj)": read_nav(_csv(tmp_path / "opk.csv", UTM,
                                                              opk=True, prj=CRS)),
        "csv x, y, z, roll, pitch, yaw (--nav-crs)": read_nav(_csv(tmp_path / "rpy.csv", UTM),
                                                              crs=CRS),
        "csv latitude, longitude, altitude, roll, pitch, yaw": read_nav(
            _csv(tmp_path / "lla.csv", _lonlat(), lonlat=True)),
    }
    for label, table in tables.items():
        c, hpr = _centres(table)
        # EXIF stores seconds of arc as rationals over 1e7: ~3 mm
        np.testing.assert_allclose(c, expect_c, atol=5e-3, err_msg=label)
        # omega, phi, kappa: through the grid axes at the camera (differenced over 1 m)
        np.testing.assert_allclose(hpr, HPR, atol=1e-7 if "omega" in label else 1e-9,
                                   err_msg=label)
    assert tables["exif"].attitude == "gimbal"
    # the grid convergence 70 km east of the central meridian at 37 N (grid north 0.46 deg
    # east of true north): kappa holds it, with its sign
    opk = _opk_at(UTM[0], HPR[0])
    assert -0.6 < ((-opk[2] - HPR[0][0]) + 180) % 360 - 180 < -0.3


def test_nav_exif_of_real_dji_frames_is_near_their_opensfm_poses():
    # SOURCE.md: the camera centres lie within about 2 m of the EXIF GPS positions;
    # the frames are TIFFs resampled with GDAL (EXIF in GDAL_METADATA, XMP kept)
    import cv2

    d = real_dir() / "orthority_ngi_qb2" / "odm"
    rec = json.loads((d / "opensfm" / "reconstruction.json").read_text())[0]
    names = sorted(rec["shots"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # rasterio: the frames have no geotransform
        table = read_exif_nav([d / "images" / f"{n}.tif" for n in names],
                              height_reference="ellipsoidal")
    assert list(table.names) == names and table.attitude == "gimbal"
    ref = rec["reference_lla"]
    frame = LocalFrame("EPSG:4979", np.array([ref["longitude"], ref["latitude"],
                                              ref["altitude"]]))
    priors = table.entries("EPSG:4979", sigma_hpr_deg=2.0)
    for n in names:
        R = cv2.Rodrigues(np.asarray(rec["shots"][n]["rotation"], float))[0]
        centre = -R.T @ np.asarray(rec["shots"][n]["translation"], float)
        prior = NavPrior.from_nav(priors[n], frame)
        off = prior.center_enu - centre
        assert np.hypot(*off[:2]) < 3.0 and abs(off[2]) < 0.1, (n, off)
        # DJI's gimbal pitch -60 is 30 deg off nadir; heading, pitch and roll within a
        # degree and a half of OpenSfM's (the gimbal holds roll 0: 0.04-0.99 deg measured)
        true = heading_pitch_roll(R, degrees=True)
        np.testing.assert_allclose((np.degrees(prior.hpr) - true + 180) % 360 - 180, 0.0,
                                   atol=1.5, err_msg=n)
        # RTK: the receiver's own sigmas, 1-2 cm
        assert max(priors[n]["sigma_center_m"]) < 0.05


def test_nav_json_crs_is_honoured_not_read_as_metres(tmp_path):
    # The same numbers under two CRSs are different places: lon/lat is not UTM metres.
    t = read_nav_json(_nav_json(tmp_path / "ll.json", "EPSG:4979", _lonlat()))
    assert t.crs.is_geographic
    np.testing.assert_allclose(t.entries(CRS, sigma_hpr_deg=2.0)["f000"]["center_crs"], UTM[0],
                               atol=5e-3)


def test_nav_exif_gimbal_versus_body_attitude(tmp_path):
    # A DJI gimbal at pitch -90 is nadir (pitch 0 here); the airframe's own angles differ.
    xmp = dji_xmp([10.0, 0.0, 0.0], flight_hpr_deg=[12.0, 4.0, -3.0])
    p = write_exif_jpeg(tmp_path / "a.jpg", np.zeros((8, 8), np.uint8), _lonlat()[0], xmp=xmp)
    np.testing.assert_allclose(read_exif_nav([p]).hpr_deg[0], [10.0, 0.0, 0.0])
    np.testing.assert_allclose(read_exif_nav([p], attitude="body").hpr_deg[0], [12.0, 4.0, -3.0])


def test_nav_exif_sea_level_altitude_needs_a_stated_reference(tmp_path):
    paths = _jpegs(tmp_path, altitude_ref=0)
    with pytest.raises(InputError, match="`height_reference`"):
        read_exif_nav(paths)
    # stated ellipsoidal: taken as is
    c, _ = _centres(read_exif_nav(paths, height_reference="ellipsoidal"))
    np.testing.assert_allclose(c, FRAME.enu_from_crs(UTM), atol=5e-3)


def test_nav_orthometric_heights_convert_through_the_geoid_or_are_refused(tmp_path):
    # EGM96 heights need PROJ's geoid grid: converted if PROJ has it, else refused
    # with the grid's name; never passed through as if they were ellipsoidal.
    from pyproj import CRS as ProjCRS
    from pyproj.transformer import TransformerGroup

    table = read_geo_txt(_geo_txt(tmp_path / "geo.txt", "EPSG:32610+5773", UTM))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # pyproj: "best transformation not available"
        grid = TransformerGroup("EPSG:32610+5773", ProjCRS(CRS).to_3d(),
                                always_xy=True).best_available
    table_e = read_geo_txt(_geo_txt(tmp_path / "geo_e.txt", "EPSG:32610", UTM))
    if grid:
        # EGM96 undulation off California is about -33 m: the ellipsoidal height is lower
        dz = table.in_crs(CRS)[:, 2] - table_e.in_crs(CRS)[:, 2]
        assert np.all((dz < -20) & (dz > -45)), dz
    else:
        with pytest.raises(InputError, match="egm96"):
            table.entries(CRS, sigma_hpr_deg=2.0)


def test_nav_plausibility_impossible_latitude_and_other_site(tmp_path):
    # UTM metres under a lon/lat CRS: latitude 4145000 is impossible
    with pytest.raises(InputError, match="latitude .* beyond \\+-90"):
        read_nav_json(_nav_json(tmp_path / "bad.json", "EPSG:4326", UTM))
    # priors 50 km away from every landmark
    db = np.array([[569000.0, 4144000.0], [571000.0, 4146000.0]])
    check_extents_overlap(UTM[:, :2], db, margin_m=2000.0, prior_what="nav", database_what="db")
    with pytest.raises(InputError, match="no prior centre lies within 2000 m of db"):
        check_extents_overlap(UTM[:, :2] + 50000.0, db, margin_m=2000.0, prior_what="nav",
                              database_what="db")


def _bad_nav_files(tmp_path):
    cases = []

    def write(name, text, expect):
        p = tmp_path / name
        p.write_text(text)
        cases.append((p, expect))

    good = json.loads(_nav_json(tmp_path / "good.json", CRS, UTM).read_text())
    write("unknown_top.json", json.dumps({**good, "datum": "WGS84"}), "'datum'")
    bad_entry = {**good, "frames": [{**good["frames"][0], "yaw_deg": 3.0}]}
    write("unknown_entry.json", json.dumps(bad_entry), "'yaw_deg'")
    no_pos = {**good, "frames": [{"frame": "a", "heading_deg": 0, "pitch_deg": 0, "roll_deg": 0}]}
    write("no_position.json", json.dumps(no_pos), "`center_crs`")
    no_crs = {k: v for k, v in good.items() if k != "crs"}
    write("no_crs.json", json.dumps(no_crs), "`crs`")
    write("bad_crs.json", json.dumps({**good, "crs": "EPSG:999999"}), "`crs`")
    write("latitude.json", json.dumps({**good, "crs": "EPSG:4326"}), "latitude")
    write("broken.json", "{", "not valid JSON")
    write("href.json", json.dumps({**good, "height_reference": "EPSG:32610"}),
          "`height_reference`")
    write("geo_crs.txt", "UTM 10\nf000.jpg 1 2 3\n", "line 1")
    write("geo_fields.txt", "EPSG:32610\nf000.jpg 1 2 3 4 5\n", "line 2: 6 fields")
    write("geo_number.txt", "EPSG:32610\nf000.jpg 1 two 3\n", "line 2")
    write("geo_lat.txt", "EPSG:4326\nf000.jpg 570000 4145000 100\n", "latitude 4.145e+06")
    write("geo_twice.txt", "EPSG:32610\nf000.jpg 1 2 3\nf000.jpg 1 2 3\n", "listed twice")
    jp = tmp_path / "nogps.jpg"
    from PIL import Image

    Image.fromarray(np.zeros((8, 8), np.uint8)).save(jp)
    cases.append((jp, "`GPSLatitude`"))
    return cases


def _read_any(path):
    if path.suffix == ".json":
        return read_nav_json(path)
    if path.suffix == ".txt":
        return read_geo_txt(path)
    return read_exif_nav([path])


def test_nav_bad_files_give_one_line_naming_the_file_and_the_key(tmp_path):
    cases = _bad_nav_files(tmp_path)
    assert len(cases) == 14
    assert_each_names_file_and_key(cases, _read_any)


def test_nav_read_navigation_dispatches_and_states_heights_once(tmp_path):
    geo = _geo_txt(tmp_path / "geo.txt", "EPSG:32610", UTM)
    assert read_nav(geo).attitude == "geo.txt"
    assert read_nav(None, _jpegs(tmp_path)).attitude == "gimbal"
    assert read_nav(_nav_json(tmp_path / "n.json", CRS, UTM)).attitude == "nav.json"
    # a vertical CRS under a 2-D CRS's heights makes it compound
    t = read_nav(geo, height_reference="EPSG:5773")
    assert t.crs.is_compound
    with pytest.raises(InputError, match="already states its heights"):
        read_nav(_geo_txt(tmp_path / "g2.txt", "EPSG:32610+5773", UTM),
                        height_reference="ellipsoidal")
    with pytest.raises(InputError, match="`attitude` 'body' applies to EXIF"):
        read_nav(geo, attitude="body")


def test_read_nav_layouts_and_batch_wide_sigmas(tmp_path):
    p = tmp_path / "nav.json"
    p.write_text(json.dumps({"frame": {"crs": "EPSG:32610", "origin": [570000, 4145000, 30]},
                             "sigma_attitude_deg": [2, 2, 2], "sigma_center_m": 5.0,
                             "frames": [{"frame": "a.tif", "center_enu": [0, 0, 900],
                                         "hpr_deg": [10, 0, 0]}]}))
    nav = read_nav(p)
    assert nav.local_frame == {"crs": "EPSG:32610", "origin": [570000.0, 4145000.0, 30.0]}
    e = nav.entries("EPSG:32610")["a"]
    assert e["sigma_hpr_deg"] == [2.0, 2.0, 2.0] and e["sigma_center_m"] == [5.0, 5.0, 5.0]
    assert nav.entry("a.tif", "EPSG:32610") == e and nav.entry("b", "EPSG:32610") is None
    np.testing.assert_allclose(NavPrior.from_nav(e, LocalFrame.from_dict(nav.local_frame))
                               .center_enu, [0, 0, 900], atol=1e-6)
    # {name: entry} and a bare list
    p.write_text(json.dumps({"crs": CRS, "b.png": {"center_crs": UTM[0].tolist(),
                                                  "hpr_deg": [0, 0, 0]}}))
    assert read_nav(p).names == ("b",)
    p.write_text(json.dumps([{"name": "c.png", "lon_deg": -122.2, "lat_deg": 37.4,
                              "height_m": 900.0, "hpr_deg": [0, 0, 0]}]))
    assert read_nav(p).names == ("c",) and read_nav(p).crs.is_geographic


def test_nav_exif_of_a_tiff_with_gps_ifds(tmp_path):
    # a TIFF whose IFD0 points to a GPS IFD (read from the open file: it used to fail
    # with "seek of closed file")
    from PIL import ExifTags, Image, TiffImagePlugin

    from data_synth.exif import _dms

    lon, lat, h = _lonlat()[0]
    info = TiffImagePlugin.ImageFileDirectory_v2()
    info[34853] = {ExifTags.GPS.GPSLatitudeRef: "N", ExifTags.GPS.GPSLatitude: _dms(lat),
                   ExifTags.GPS.GPSLongitudeRef: "W", ExifTags.GPS.GPSLongitude: _dms(lon),
                   ExifTags.GPS.GPSAltitudeRef: b"\x02",
                   ExifTags.GPS.GPSAltitude: TiffImagePlugin.IFDRational(round(h * 100), 100)}
    info[700] = dji_xmp(HPR[0])
    path = tmp_path / "f000.tif"
    Image.fromarray(np.zeros((8, 8), np.uint8)).save(path, format="TIFF", tiffinfo=info)
    e = read_exif_nav([path]).entries(CRS, sigma_xy_m=20.0, sigma_z_m=10.0, sigma_hpr_deg=2.0)
    np.testing.assert_allclose(e["f000"]["center_crs"], UTM[0], atol=5e-3)
    np.testing.assert_allclose(e["f000"]["hpr_deg"], HPR[0], atol=1e-9)


def test_nav_exif_decimal_degrees_through_gdal_warn_of_their_precision(tmp_path):
    # GDAL prints rationals with 6 significant digits: decimal degrees in one rational
    # lose up to 1e-3 deg; degrees, minutes, seconds keep millimetres (no warning)
    from PIL import ExifTags, Image
    from PIL.TiffImagePlugin import IFDRational

    from aerial_ldp.errors import AerialLDPWarning

    lon, lat, h = _lonlat()[0]
    ex = Image.Exif()
    gps = ex.get_ifd(ExifTags.IFD.GPSInfo)
    gps[ExifTags.GPS.GPSLatitudeRef] = "N"
    gps[ExifTags.GPS.GPSLatitude] = (IFDRational(round(lat * 1e7), 10**7), IFDRational(0, 1),
                                     IFDRational(0, 1))
    gps[ExifTags.GPS.GPSLongitudeRef] = "W"
    gps[ExifTags.GPS.GPSLongitude] = (IFDRational(round(-lon * 1e7), 10**7), IFDRational(0, 1),
                                      IFDRational(0, 1))
    gps[ExifTags.GPS.GPSAltitudeRef] = b"\x02"
    gps[ExifTags.GPS.GPSAltitude] = IFDRational(round(h * 100), 100)
    jpeg = tmp_path / "f000.jpg"
    Image.fromarray(np.zeros((8, 8), np.uint8)).save(jpeg, exif=ex, xmp=dji_xmp(HPR[0]))
    with warnings.catch_warnings():
        warnings.simplefilter("error", AerialLDPWarning)
        read_exif_nav([jpeg])  # the camera's own file: exact, no warning
    (tiff,) = _gdal_tiffs([jpeg])
    with pytest.warns(AerialLDPWarning, match="6 significant digits"):
        read_exif_nav([tiff])
    dms = tmp_path / "dms"
    dms.mkdir()
    with warnings.catch_warnings():
        warnings.simplefilter("error", AerialLDPWarning)
        read_exif_nav(_gdal_tiffs(_jpegs(dms)))


def test_nav_sigma_min_m_raises_stated_sigmas_not_the_given_defaults(tmp_path):
    # EXIF without accuracies: the user's default is taken as given, even below the floor
    table = read_exif_nav(_jpegs(tmp_path))
    e = table.entries(CRS, sigma_xy_m=0.5, sigma_z_m=0.5, sigma_hpr_deg=2.0, sigma_min_m=1.0)
    assert e["f000"]["sigma_center_m"] == [0.5, 0.5, 0.5]
    assert "sigma_center_stated_m" not in e["f000"]
    # a nav.json stating 1 cm: raised, and the stated sigmas kept
    path = _nav_json(tmp_path / "rtk.json", CRS, UTM)
    nav = json.loads(path.read_text())
    nav["sigma_center_m"] = [0.01, 0.01, 0.02]
    path.write_text(json.dumps(nav))
    e = read_nav_json(path).entries(CRS, sigma_hpr_deg=2.0, sigma_min_m=1.0)
    assert e["f000"]["sigma_center_m"] == [1.0, 1.0, 1.0]
    assert e["f000"]["sigma_center_stated_m"] == [0.01, 0.01, 0.02]


def test_a_frame_or_a_binary_file_given_as_navigation_is_one_line_naming_it(tmp_path):
    from aerial_ldp.errors import DataFileError
    from aerial_ldp.io.navigation import read_nav

    frame = tmp_path / "DJI_0001.JPG"
    frame.write_bytes(b"\xff\xd8\xff\xe1 not a navigation file")
    with pytest.raises(InputError, match=r"DJI_0001.JPG` is an image, not a navigation file.*"
                                         r"leave out --nav"):
        read_nav(frame)
    binary = tmp_path / "nav.json"
    binary.write_bytes(b"\x00\x90\xff\xfe" * 8)
    with pytest.raises(DataFileError, match=r"navigation file `.*nav.json` is not text"):
        read_nav(binary)
