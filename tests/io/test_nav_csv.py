"""The CSV with a header (Orthority's exterior parameters): real files read in place, bad ones named."""

import json
import warnings

import cv2
import numpy as np
import pytest

from aerial_ldp.camera import heading_pitch_roll
from aerial_ldp.errors import AerialLDPWarning, DataFileError, InputError
from aerial_ldp.frontend.predict import NavPrior
from aerial_ldp.geo.frame import LocalFrame
from aerial_ldp.io.navigation import read_exif_nav, read_nav, read_nav_csv
from tests.io._bad_files import assert_each_names_file_and_key
from tests.real_data import real_dir

ORTHORITY = real_dir() / "orthority_ngi_qb2"


def _angle(a):
    return (np.asarray(a) + 180.0) % 360.0 - 180.0


def _opensfm():
    rec = json.loads((ORTHORITY / "odm" / "opensfm" / "reconstruction.json").read_text())[0]
    ref = rec["reference_lla"]
    frame = LocalFrame("EPSG:4979", np.array([ref["longitude"], ref["latitude"], ref["altitude"]]))
    poses = {}
    for n, shot in rec["shots"].items():
        R = cv2.Rodrigues(np.asarray(shot["rotation"], float))[0]
        poses[n] = (R, -R.T @ np.asarray(shot["translation"], float))
    return frame, poses


def _priors(table, frame):
    entries = table.entries(frame.pyproj_crs.to_wkt(), sigma_xy_m=1.0, sigma_z_m=1.0,
                            sigma_hpr_deg=1.0)
    return {n: NavPrior.from_nav(e, frame) for n, e in entries.items()}


def test_orthority_csvs_of_the_real_ngi_frames_give_their_true_poses():
    # ngi_xyz_opk.csv (+ .prj, a transverse Mercator): the poses the benchmark's NGI truth is
    # fitted from (camera_pos_ori.txt, through its own projector)
    from pipelines.real_pairs import ngi_cases

    table = read_nav(ORTHORITY / "io" / "ngi_xyz_opk.csv")
    assert table.crs.is_projected and len(table) == 4 and table.attitude == "csv"
    seen = set()
    for case in ngi_cases(qb2=False, across=True):
        name = next(n for n in table.names if case.name.split()[1].split("<")[0] in n)
        if name in seen:
            continue
        seen.add(name)
        prior = _priors(table, case.frame)[name]
        # 0.4-0.5 m in height, 0.1-0.3 m across: the truth is a fit over the whole frame
        assert np.linalg.norm(prior.center_enu - case.pose.center) < 1.0, name
        np.testing.assert_allclose(_angle(np.degrees(prior.hpr)
                                          - heading_pitch_roll(case.pose, degrees=True)),
                                   0.0, atol=0.05, err_msg=name)
    assert len(seen) == 4


def test_orthority_csvs_of_the_real_dji_frames():
    frame, poses = _opensfm()
    # odm_lla_rpy.csv holds the frames' EXIF (RTK GPS, gimbal angles): the same priors as
    # the EXIF reader's, to millimetres; its `other` column is named as not read
    with pytest.warns(AerialLDPWarning, match="column.s. other not read"):
        lla = _priors(read_nav(ORTHORITY / "io" / "odm_lla_rpy.csv"), frame)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # rasterio: the frames have no geotransform
        exif = _priors(read_exif_nav(sorted((ORTHORITY / "odm" / "images").glob("*.tif")),
                                     height_reference="ellipsoidal"), frame)
    assert sorted(lla) == sorted(exif) == sorted(poses)
    for n in poses:
        assert np.linalg.norm(lla[n].center_enu - exif[n].center_enu) < 0.01, n
        np.testing.assert_allclose(_angle(np.degrees(lla[n].hpr - exif[n].hpr)), 0.0, atol=0.06)
    # odm_xyz_opk.csv: UTM with no .prj, so the CRS is the user's; Orthority's own conversion
    # of the OpenSfM poses (topocentric) to UTM: 1.4-2.4 m, and the heading 0.86 deg off,
    # the grid convergence there (lon 120.95, zone 51's meridian 123), which the file's
    # kappa leaves out -- this reader keeps it (round trip in test_navigation.py)
    with pytest.raises(InputError, match="no CRS.*odm_xyz_opk.prj.*--nav-crs"):
        read_nav(ORTHORITY / "io" / "odm_xyz_opk.csv")
    opk = _priors(read_nav(ORTHORITY / "io" / "odm_xyz_opk.csv", crs="EPSG:32651"), frame)
    for n, (R, centre) in poses.items():
        assert np.linalg.norm(opk[n].center_enu - centre) < 2.5, n
        off = _angle(np.degrees(opk[n].hpr) - heading_pitch_roll(R, degrees=True))
        np.testing.assert_allclose(off, [-0.855, 0.0, 0.0], atol=0.01, err_msg=n)


def test_a_geo_txt_is_still_read_as_a_geo_txt_and_crs_applies_to_a_csv_only(tmp_path):
    geo = tmp_path / "geo.csv"
    geo.write_text("EPSG:32610\nf000.jpg 570000 4145000 1200 10 0 0\n")
    assert read_nav(geo).attitude == "geo.txt"
    with pytest.raises(InputError, match="states its own CRS"):
        read_nav(geo, crs="EPSG:32610")
    with pytest.raises(InputError, match="applies to a CSV"):
        read_nav(None, [], crs="EPSG:32610")


def test_nav_csv_bad_files_give_one_line_naming_the_file_and_the_key(tmp_path):
    def csv(name, text, prj=None):
        p = tmp_path / name
        p.write_text(text)
        if prj:
            p.with_suffix(".prj").write_text(prj)
        return p

    head = "filename,x,y,z,omega,phi,kappa\n"
    row = "a.jpg,570000,4145000,1200,0,0,10\n"
    cases = [
        (csv("noatt.csv", "filename,x,y,z\na,1,2,3\n"), "an attitude"),
        (csv("twoatt.csv", "filename,x,y,z,roll,pitch,yaw,omega,phi,kappa\n"
                           "a,1,2,3,0,0,0,0,0,0\n"), "two positions or two attitudes"),
        (csv("llaopk.csv", "filename,latitude,longitude,altitude,omega,phi,kappa\n"
                           "a,37,-122,100,0,0,0\n"), "projected grid"),
        (csv("nocrs.csv", head + row), "no CRS"),
        (csv("geoprj.csv", head + row, prj="EPSG:4326"), "need a projected CRS"),
        (csv("short.csv", head + "a.jpg,570000,4145000\n", prj="EPSG:32610"), "line 2: 3 fields"),
        (csv("nan.csv", head + "a.jpg,570000,north,1200,0,0,10\n", prj="EPSG:32610"),
         "line 2: y 'north' is not a number"),
        (csv("cams.csv", "filename,x,y,z,omega,phi,kappa,camera\n"
                         "a,570000,4145000,1200,0,0,10,cam1\nb,570000,4145000,1200,0,0,10,cam2\n",
             prj="EPSG:32610"), "2 cameras"),
        (csv("empty.csv", head), "no frames"),
        (csv("noomega.csv", head + "a.jpg,570000,4145000,1200,,2,10\n", prj="EPSG:32610"),
         "line 2: omega '' is not a number"),
        (csv("nanx.csv", head + "a.jpg,nan,4145000,1200,0,2,10\n", prj="EPSG:32610"),
         "line 2: x 'nan' is not a finite number"),
        (csv("far.csv", head + "a.jpg,1e300,4145000,1200,0,2,10\n", prj="EPSG:32610"),
         "line 2: x, y 1e+300"),
        (csv("noname.csv", head + ",570000,4145000,1200,0,2,10\n", prj="EPSG:32610"),
         "line 2: no frame name"),
        (csv("latin1.csv", "filename;x;y;z;omega;phi;kappa\n", prj="EPSG:32610"), "UTF-8"),
    ]
    # a Latin-1 name (not UTF-8): said, not a traceback
    (tmp_path / "latin1.csv").write_bytes("filename;x;y;z;omega;phi;kappa\n"
                                          "é.jpg;570000;4145000;1200;0;2;10\n".encode("latin-1"))
    assert_each_names_file_and_key(cases, read_nav_csv)
    # a row after the header is a row, even one starting with `#`: never dropped unseen
    hashed = read_nav_csv(csv("hashrow.csv", head + row + "#b.jpg,570000,4145000,1200,0,2,10\n",
                              prj="EPSG:32610"))
    assert hashed.names == ("a", "#b")
    # the OPK text's CRS comment against a .prj; its rotation matrix against its angles
    opk_text = ("# CoordinateSystem: WGS 84 / UTM zone 11N (EPSG::32611)\n# PhotoID, X, Y, Z, "
                "Omega, Phi, Kappa, r11, r12, r13, r21, r22, r23, r31, r32, r33\n"
                "a.jpg\t570000\t4145000\t1200\t0\t0\t10\t" + "\t".join(["1", "0", "0"] * 3)
                + "\n")
    with pytest.raises(InputError, match="its `# CoordinateSystem` comment .* differ"):
        read_nav_csv(csv("opk_crs.txt", opk_text, prj="EPSG:32610"))
    with pytest.raises(DataFileError, match="line 3: r11..r33 are not the rotation"):
        read_nav_csv(csv("opk_matrix.txt", opk_text))
    # the file at fault is the .prj
    with pytest.raises(DataFileError, match=r"badprj\.prj` is not a CRS"):
        read_nav_csv(csv("badprj.csv", head + row, prj="not a crs"))
    # a .prj and a --nav-crs that disagree: neither wins
    with pytest.raises(InputError, match="differ"):
        read_nav_csv(csv("both.csv", head + row, prj="EPSG:32610"), crs="EPSG:32611")
    assert read_nav_csv(tmp_path / "both.csv", crs="EPSG:32610").crs.to_epsg() == 32610


def test_nav_csv_layouts_users_have(tmp_path):
    # comment lines before the header, Metashape's `#Label` header, tab / semicolon / colon
    # delimiters, decimal commas, empty rows, lat/lon/alt names, no height column, UTF-16
    # (Excel's "Unicode text"), a .prj with a byte-order mark: the same frame
    from tests.io.test_navigation import HPR, UTM, _lonlat

    lon, lat, h = map(float, _lonlat()[0])
    heading, pitch, roll = map(float, HPR[0])
    texts = {
        "comments.csv": f"# exported 2026-12-17\n# Cameras (1)\nfilename,latitude,longitude,"
                        f"altitude,roll,pitch,yaw\nf000.jpg,{lat!r},{lon!r},{h!r},{roll},{pitch},"
                        f"{heading}\n",
        "label.txt": f"#Label\tLat\tLon\tAlt\tRoll\tPitch\tYaw\nf000.jpg\t{lat!r}\t{lon!r}"
                     f"\t{h!r}\t{roll}\t{pitch}\t{heading}\n",
        "semicolon.csv": f"image;lat;lng;alt;roll;pitch;yaw\nf000;{lat!r};{lon!r};{h!r};{roll};"
                         f"{pitch};{heading}\n",
        "colon.csv": f"filename:lat:lon:alt:roll:pitch:yaw\nf000:{lat!r}:{lon!r}:{h!r}:{roll}:"
                     f"{pitch}:{heading}\n",
        # a `#Label` header with colons, after a `# Key: value` comment naming columns too
        "label_colon.txt": f"# Units: X, Y: degree; Z: metre\n#Label:Lat:Lon:Alt:Roll:Pitch:Yaw\n"
                           f"f000.jpg:{lat!r}:{lon!r}:{h!r}:{roll}:{pitch}:{heading}\n",
        # Excel's CSV where the decimal mark is a comma: semicolons, decimal commas, and the
        # empty rows a spreadsheet leaves below its data
        "excel_eu.csv": ("filename;latitude;longitude;altitude;roll;pitch;yaw\n"
                         + ";".join(["f000.jpg"] + [repr(v).replace(".", ",") for v in
                                                    (lat, lon, h, roll, pitch, heading)])
                         + "\n;;;;;;\n;;;;;;\n"),
        # and its tab-separated text
        "excel_eu_tab.txt": ("filename\tlatitude\tlongitude\taltitude\troll\tpitch\tyaw\n"
                             + "\t".join(["f000.jpg"] + [repr(v).replace(".", ",") for v in
                                                         (lat, lon, h, roll, pitch, heading)])
                             + "\n"),
        "trailing_commas.csv": f"filename,latitude,longitude,altitude,roll,pitch,yaw\nf000.jpg,"
                               f"{lat!r},{lon!r},{h!r},{roll},{pitch},{heading}\n,,,,,,\n",
        # Pix4D's image geolocation names, its accuracies read as the sigmas
        "pix4d.csv": f"imagename,latitude,longitude,altitude,yaw,pitch,roll,accuracy_horz,"
                     f"accuracy_vert\nf000.jpg,{lat!r},{lon!r},{h!r},{heading},{pitch},{roll},"
                     "0.05,0.1\n",
    }
    paths = []
    for name, text in texts.items():
        paths.append(tmp_path / name)
        paths[-1].write_text(text)
    utf16 = tmp_path / "utf16.csv"
    utf16.write_bytes(texts["comments.csv"].encode("utf-16"))
    paths.append(utf16)
    for p in paths:
        t = read_nav(p)
        assert t.names == ("f000",) and t.attitude == "csv", p.name
        e = t.entries("EPSG:32610", sigma_xy_m=1.0, sigma_z_m=1.0, sigma_hpr_deg=1.0)["f000"]
        np.testing.assert_allclose(e["center_crs"], UTM[0], atol=5e-3, err_msg=p.name)
        np.testing.assert_allclose(e["hpr_deg"], HPR[0], atol=1e-9, err_msg=p.name)
        if p.name == "pix4d.csv":
            assert e["sigma_center_m"] == [0.05, 0.05, 0.1]
    # a frame name that looks like a decimal comma keeps its comma
    named = tmp_path / "named.csv"
    named.write_text(texts["excel_eu.csv"].replace("f000.jpg", "0001,5"))
    assert read_nav(named).names == ("0001,5",)
    # no height column: the frame has no height, said when its prior is made
    flat = tmp_path / "flat.csv"
    flat.write_text(f"filename,x,y,roll,pitch,yaw\nf000,{UTM[0][0]},{UTM[0][1]},0,0,10\n")
    flat.with_suffix(".prj").write_bytes("\ufeffEPSG:32610".encode("utf-8"))
    with pytest.raises(InputError, match="`f000` has no height"):
        read_nav(flat).entries("EPSG:32610", sigma_xy_m=1.0, sigma_z_m=1.0, sigma_hpr_deg=1.0)
