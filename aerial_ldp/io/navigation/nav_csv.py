"""A CSV of frames with a header naming its columns (Orthority's exterior parameters and their kin).

One row per frame; comma, semicolon, colon, tab or space separated
(sniffed), values optionally quoted; UTF-8 (or UTF-16 with its byte-order
mark). The header is the first line; ``#`` lines before it are comments, and
a leading ``#`` on the header itself is read past (``#Label,X,...``). Names
are case-insensitive. Columns:

* ``filename`` (or ``image``, ``imagename``, ``label``, ``photoid``,
  ``name``): the frame, with or without its extension (the stem is its key);
* the position: ``x, y[, z]`` in the file's CRS (a ``.prj`` beside the file,
  WKT, PROJ string or ``EPSG:code``, as Orthority and ESRI keep it; or the
  ``crs`` argument, ``aerial-ldp georef --nav-crs``, or a Metashape-style
  ``# CoordinateSystem: NAME (EPSG::code)`` comment before the header, as in
  the OPK text ``aerial-ldp georef`` writes), or ``latitude,
  longitude[, altitude]`` (or ``lat``, ``lon`` / ``long`` / ``lng``, ``alt``)
  in degrees on WGS 84 with ellipsoidal heights (as
  Orthority reads them; ``--height-reference`` for another vertical datum);
* the attitude: ``omega, phi, kappa`` in degrees, the PATB angles of
  Orthority, Metashape and Pix4D (camera x right, y up, z back, to the grid
  of the projected CRS at the camera: kappa holds the grid convergence), or
  ``roll, pitch, yaw`` in degrees as Orthority, OpenDroneMap and Pix4D
  define them (a body x forward = image top, y right, z down, in local
  north-east-down: yaw 0 = image top to true north, pitch 0 = nadir) --
  this package's roll, pitch and heading;
* accuracies (optional, 1 sigma): ``sigma_xy_m``, ``sigma_z_m``,
  ``sigma_hpr_deg``, as nav.json names them (or Pix4D's ``accuracy_horz``,
  ``accuracy_vert``);
* ``camera`` (optional): the camera's id; a batch has one camera, so the
  rows must name one;
* ``r11 .. r33`` (optional, with omega, phi, kappa): their rotation matrix
  ``R_photo_from_grid`` as Metashape's OPK text has it; checked against the
  angles.

Omega/phi/kappa with a latitude/longitude position is refused (the angles
refer to a projected grid the file does not give), and so is a file without
a header (Orthority's legacy column order cannot be told from a geo.txt).
Angles are read as degrees: a file in radians must be converted (nothing in
it says so). A missing or non-finite position or attitude, an empty frame
name, a row of another length than the header are errors naming the line;
an empty height or accuracy is "not given". Other columns are read past,
with a warning naming them.

References
----------
Fischler & Bolles (1981), Sec. IV.E (a navigation prior of every frame).
"""

from __future__ import annotations

import csv
import os
import re
import warnings
from pathlib import Path

import numpy as np
from pyproj import CRS

from aerial_ldp.camera import R_PHOTO_FROM_CAM, heading_pitch_roll, rotation_from_omega_phi_kappa
from aerial_ldp.errors import AerialLDPWarning, DataFileError, InputError
from aerial_ldp.geo.crs import enu_from_grid_at
from aerial_ldp.geo.frame import LocalFrame
from aerial_ldp.io.navigation.records import Navigation, frame_name, navigation_table

__all__ = ["read_nav_csv", "is_nav_csv"]

_NAME_KEYS = ("filename", "image", "imagename", "image_name", "label", "photoid", "name")
_XYZ = ("x", "y", "z")
_LLA = ("latitude", "longitude", "altitude")
_OPK = ("omega", "phi", "kappa")
_RPY = ("roll", "pitch", "yaw")
_SIGMAS = ("sigma_xy_m", "sigma_z_m", "sigma_hpr_deg")
# Metashape's OPK text (and this package's export) adds omega/phi/kappa's rotation matrix
_MATRIX = tuple(f"r{i}{j}" for i in (1, 2, 3) for j in (1, 2, 3))
_CAMERA = "camera"
# the WGS 84 of a latitude/longitude table: 2-D, so that a height reference can be put under it
_LLA_CRS = "EPSG:4326"
_SYNONYMS = {"lat": "latitude", "lon": "longitude", "long": "longitude", "lng": "longitude",
             "alt": "altitude",
             # Pix4D's image geolocation file names its 1-sigma accuracies so (metres)
             "accuracy_horz": "sigma_xy_m", "accuracy_vert": "sigma_z_m"}
_KNOWN = {*_NAME_KEYS, *_XYZ, *_LLA, *_OPK, *_RPY, *_SIGMAS, _CAMERA, *_SYNONYMS}
_DELIMITERS = ",;:\t "
_DECIMAL_COMMA = re.compile(r"^[+-]?\d*,\d+$")


def _canonical(name: str) -> str:
    name = name.strip().strip("'\"").strip().lower()
    return _SYNONYMS.get(name, name)


def _header_names(line: str) -> list[str]:
    text = line.strip().lstrip("#").strip()
    return [_canonical(t) for t in re.split(r"[,;:\t ]+", text) if t.strip("'\"")]


def _is_header(line: str) -> bool:
    """A line naming the frame column, or at least two of the columns this reader knows."""
    names = set(_header_names(line))
    return bool(names & set(_NAME_KEYS)) or len(names & _KNOWN) >= 2


def _text(path: Path) -> str:
    raw = path.read_bytes()
    try:
        if raw[:2] in (b"\xff\xfe", b"\xfe\xff"):  # Excel's "Unicode text"
            return raw.decode("utf-16")
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as error:
        raise DataFileError(f"`{path}` is not UTF-8 text ({error}); save it as UTF-8") from error


_KEY_COMMENT = re.compile(r"^#\s*([A-Za-z][A-Za-z ]*):")


def _key_comment(text: str) -> bool:
    """A ``# Key: value`` comment ("# CoordinateSystem: ...", "# Units: X, Y: ..."), however
    many column names its value holds; not a colon-separated header ("#Label:lat:lon:...")."""
    m = _KEY_COMMENT.match(text)
    return bool(m) and _canonical(m.group(1)) not in _KNOWN


def _header_line(lines: list[str]) -> int | None:
    """Index of the header: the first line not a ``#`` comment, or a ``#`` line that is one."""
    for i, line in enumerate(lines):
        text = line.strip()
        if not text:
            continue
        if text.startswith("#") and (_key_comment(text) or not _is_header(text)):
            continue
        return i if _is_header(text) else None
    return None


def is_nav_csv(path: str | os.PathLike) -> bool:
    """Whether ``path`` starts (after ``#`` comments) with a header of known column names."""
    path = Path(path)
    return _header_line(_text(path).splitlines()) is not None


def _read_rows(path: Path) -> tuple[list[str], list[list[str]], list[int], list[str]]:
    """The header's names, the rows' fields, their line numbers, the comments before it."""
    lines = _text(path).splitlines()
    at = _header_line(lines)
    if at is None:
        raise DataFileError(f"`{path}` has no header naming its columns (filename, x, y, z or "
                            "latitude, longitude, altitude, and omega, phi, kappa or roll, "
                            "pitch, yaw)")
    head = lines[at].strip().lstrip("#").strip()
    rest = [(i, s) for i, s in enumerate(lines[at + 1:], start=at + 2) if s.strip()]
    # the rows' dialect from the rows (a Metashape export heads its tab-separated rows
    # with a comma-separated `# PhotoID, X, Y, ...`)
    sample = "\n".join([s for _, s in rest[:50]] or [head])
    try:
        if "," not in head and any(c in head for c in ";\t"):
            # a semicolon or tab header (Excel's CSV or tab-separated text where the decimal
            # mark is a comma): its rows' decimal commas would have the sniffer take the
            # comma for the delimiter
            raise csv.Error("the header's delimiter")
        dialect = csv.Sniffer().sniff(sample, delimiters=_DELIMITERS)
    except csv.Error:  # rows of unequal length (reported below, with their line): the header's
        delimiter = next((c for c in ",;\t:" if c in head), " ")
        quote = "'" if head.startswith("'") else '"'
        dialect = type("HeaderDialect", (csv.excel,), {"delimiter": delimiter,
                                                        "quotechar": quote})
    dialect.skipinitialspace = dialect.delimiter != " "
    rows, numbers = [], []
    number = at + 1
    try:
        names = [_canonical(n) for n in next(csv.reader([head], dialect=dialect))]
        if rest:
            first = [f for f in next(csv.reader([rest[0][1].strip()], dialect=dialect))
                     if f.strip() or dialect.delimiter != " "]
            if len(names) != len(first):  # a header with a delimiter of its own
                names = [_canonical(n) for n in re.split(r"\s*[,;:\t]\s*|\s+", head) if n]
        numeric = {i for i, n in enumerate(names) if n not in _NAME_KEYS and n != _CAMERA}
        for number, line in rest:
            fields = [f.strip() for f in next(csv.reader([line.strip()], dialect=dialect))]
            if dialect.delimiter == " ":
                fields = [f for f in fields if f]  # runs of spaces align the columns
            if not any(fields):  # a spreadsheet's empty row (",,,,"): a blank line
                continue
            if dialect.delimiter != ",":  # decimal commas ("24,68027804"), Excel's in Europe,
                # in the numbers' columns (a frame named "0001,5" keeps its name)
                fields = [f.replace(",", ".") if i in numeric and _DECIMAL_COMMA.match(f) else f
                          for i, f in enumerate(fields)]
            if len(fields) != len(names):
                raise DataFileError(f"`{path}` line {number}: {len(fields)} fields, the header "
                                    f"names {len(names)} ({', '.join(names)})")
            rows.append(fields)
            numbers.append(number)
    except csv.Error as error:
        raise DataFileError(f"`{path}` line {number}: {error}") from error
    if not rows:
        raise DataFileError(f"`{path}` has a header and no frames")
    return names, rows, numbers, lines[:at]


# Metashape's camera exports state their CRS in a comment: "# CoordinateSystem: NAME (EPSG::32610)"
_COMMENT_CRS = re.compile(r"^#\s*CoordinateSystem:.*\((\w+)::(\w+)\)\s*$", re.IGNORECASE)


def _comment_crs(path: Path, comments: list[str]) -> CRS | None:
    """The CRS a ``# CoordinateSystem: ... (EPSG::code)`` comment before the header states."""
    for line in comments:
        m = _COMMENT_CRS.match(line.strip())
        if m:
            try:
                return CRS.from_authority(m.group(1), m.group(2))
            except Exception as error:  # pyproj.exceptions.CRSError
                raise DataFileError(f"`{path}`: `{line.strip()}` names no CRS PROJ knows "
                                    f"({error})") from error
    return None


def _file_crs(path: Path, crs, geographic: bool, comments: list[str]) -> CRS | None:
    """The CRS the file's positions are in, from whichever of ``crs``, the ``.prj`` beside it
    and a ``# CoordinateSystem`` comment state one (they must agree; None: none does)."""
    prj = path.with_suffix(".prj")
    stated = []
    if crs is not None:
        try:
            stated.append(("`crs`", CRS.from_user_input(crs)))
        except Exception as error:  # pyproj.exceptions.CRSError
            raise InputError(f"the navigation CRS {crs!r} (`--nav-crs`) is not a CRS: "
                             f"{error}") from error
    if prj.is_file():
        try:
            stated.append((f"`{prj}`", CRS.from_user_input(_text(prj).strip())))
        except Exception as error:  # pyproj.exceptions.CRSError
            raise DataFileError(f"`{prj}` is not a CRS (WKT, PROJ or EPSG:code): {error}") from error
    comment = _comment_crs(path, comments)
    if comment is not None:
        stated.append(("its `# CoordinateSystem` comment", comment))
    for where, other in stated[1:]:
        if not stated[0][1].equals(other):
            raise InputError(f"`{path}`: {stated[0][0].replace('`crs`', '`--nav-crs`')} "
                             f"({stated[0][1].name}) and {where} ({other.name}) differ; give "
                             "one or the other")
    if not stated:
        return None
    where, found = stated[0]
    if geographic and not found.is_geographic:
        raise InputError(f"`{path}`: latitude/longitude positions, but {where} is "
                         f"{found.name}, not a geographic CRS")
    if not geographic and found.is_geographic:
        raise InputError(f"`{path}`: x, y, z positions need a projected CRS; {where} is "
                         f"{found.name} (name the columns latitude, longitude, altitude)")
    return found


def _hpr_from_opk(crs: CRS, xyz: np.ndarray, opk_deg: np.ndarray, where) -> np.ndarray:
    """(N, 3) heading, pitch, roll (deg, local NED at each camera) from grid omega/phi/kappa.

    ``where(i)``: the message prefix naming row ``i``'s file and line.
    """
    wkt = crs.to_wkt()
    out = np.empty_like(opk_deg)
    for i, (p, a) in enumerate(zip(xyz, opk_deg)):  # a few frames per file, not a hot path
        z = p[2] if np.isfinite(p[2]) else 0.0
        at = np.array([p[0], p[1], z])
        try:
            with np.errstate(invalid="ignore", over="ignore"):  # a place off the CRS: below
                R_enu_from_grid = enu_from_grid_at(LocalFrame(wkt, at), at)
        except (InputError, ValueError, np.linalg.LinAlgError) as error:
            raise DataFileError(f"{where(i)}: x, y {p[0]:g}, {p[1]:g} is not a place in "
                                f"{crs.name} ({error})") from error
        R_cam_from_grid = rotation_from_omega_phi_kappa(a, degrees=True)
        out[i] = heading_pitch_roll(R_cam_from_grid @ R_enu_from_grid.T, degrees=True)
    return out


def _check_matrix(m: np.ndarray, opk_deg: np.ndarray, where) -> None:
    """The rows' ``r11..r33`` (``R_photo_from_grid``, row-major) are their omega/phi/kappa's."""
    for i, (row, a) in enumerate(zip(m, opk_deg)):
        M = R_PHOTO_FROM_CAM @ rotation_from_omega_phi_kappa(a, degrees=True)
        if not np.allclose(row.reshape(3, 3), M, atol=1e-6):
            raise DataFileError(f"{where(i)}: r11..r33 are not the rotation of its omega, phi, "
                                "kappa (another convention?)")


def read_nav_csv(path: str | os.PathLike, *, crs=None) -> Navigation:
    """A CSV of frames with a header (:mod:`aerial_ldp.io.navigation.nav_csv`).

    Parameters
    ----------
    path : path
    crs : CRS-like, optional
        The CRS of the positions, for a file without a ``.prj`` beside it
        (x, y, z: projected; latitude, longitude: geographic, default WGS 84).

    Raises
    ------
    DataFileError, InputError
        One line naming the file (and the line or column) for a missing
        column, a bad value, a CRS that is missing or disagrees, several
        cameras, OPK angles with a latitude/longitude position.
    """
    path = Path(path)
    if not path.is_file():
        raise DataFileError(f"navigation file `{path}` does not exist")
    names, rows, numbers, comments = _read_rows(path)
    col = {n: i for i, n in enumerate(names)}
    if len(col) != len(names):
        raise DataFileError(f"`{path}`: a column is named twice ({', '.join(names)})")
    name_key = next((k for k in _NAME_KEYS if k in col), None)
    # the height is optional (a frame without one is refused when its prior is made)
    has_xyz, has_lla = set(_XYZ[:2]) <= set(col), set(_LLA[:2]) <= set(col)
    has_opk, has_rpy = set(_OPK) <= set(col), set(_RPY) <= set(col)
    if name_key is None or not (has_xyz or has_lla) or not (has_opk or has_rpy):
        raise DataFileError(
            f"`{path}`: the header must name the frame ({' or '.join(_NAME_KEYS[:2])}), a "
            "position (x, y[, z] or latitude, longitude[, altitude]) and an attitude (omega, phi, "
            f"kappa or roll, pitch, yaw); it names {', '.join(names)}")
    if has_xyz and has_lla or has_opk and has_rpy:
        raise DataFileError(f"`{path}`: two positions or two attitudes ({', '.join(names)}); "
                            "keep one")
    if has_lla and has_opk:
        raise DataFileError(f"`{path}`: omega, phi, kappa refer to a projected grid, but the "
                            "positions are latitude/longitude: give x, y, z in that CRS (with "
                            "its .prj), or roll, pitch, yaw")
    pos_keys, att_keys = (_XYZ if has_xyz else _LLA), (_OPK if has_opk else _RPY)
    read = {name_key, *pos_keys, *att_keys, *_SIGMAS, _CAMERA,
            *(_MATRIX if has_opk and set(_MATRIX) <= set(col) else ())}
    ignored = [n for n in names if n not in read]
    if ignored:
        warnings.warn(f"`{path}`: column(s) {', '.join(ignored)} not read", AerialLDPWarning,
                      stacklevel=2)
    if _CAMERA in col:
        cameras = sorted({r[col[_CAMERA]] for r in rows} - {""})
        if len(cameras) > 1:
            raise DataFileError(f"`{path}`: {len(cameras)} cameras ({', '.join(cameras)}); a "
                                "batch has one camera: georeference each camera's frames apart")

    def where(i: int) -> str:
        return f"`{path}` line {numbers[i]}"

    def numbers_of(keys, required) -> np.ndarray:
        """(N, len(keys)); an empty cell of an optional column is NaN, "not given"."""
        out = np.full((len(rows), len(keys)), np.nan)
        for j, key in enumerate(keys):
            if key not in col:
                continue
            for i, r in enumerate(rows):
                text = r[col[key]]
                if not text and key not in required:
                    continue
                try:
                    out[i, j] = float(text)
                except ValueError:
                    raise DataFileError(f"{where(i)}: {key} {text!r} is not a number") from None
                if not np.isfinite(out[i, j]):
                    raise DataFileError(f"{where(i)}: {key} {text!r} is not a finite number")
        return out

    for i, r in enumerate(rows):
        if not r[col[name_key]]:
            raise DataFileError(f"{where(i)}: no frame name ({name_key})")
    pos = numbers_of(pos_keys, required=pos_keys[:2])
    att = numbers_of(att_keys, required=att_keys)
    file_crs = _file_crs(path, crs, geographic=has_lla, comments=comments)
    if has_lla:
        file_crs = file_crs or CRS.from_user_input(_LLA_CRS)
        pos = pos[:, [1, 0, 2]]  # always_xy: longitude first
    elif file_crs is None:
        raise InputError(f"`{path}`: x, y, z with no CRS: put it in `{path.with_suffix('.prj').name}` "
                         "beside the file (WKT, PROJ or EPSG:code), or give `--nav-crs`")
    if has_opk and set(_MATRIX) <= set(col):
        _check_matrix(numbers_of(_MATRIX, required=_MATRIX), att, where)
    if has_opk:
        hpr = _hpr_from_opk(file_crs, pos, att, where)
    else:
        hpr = att[:, [2, 1, 0]]  # roll, pitch, yaw -> heading, pitch, roll
    sig = numbers_of(_SIGMAS, required=())
    shpr = np.repeat(sig[:, 2:3], 3, axis=1)
    frames = [frame_name(r[col[name_key]]) for r in rows]
    return navigation_table(path, file_crs, frames, pos, hpr, sig[:, 0], sig[:, 1], shpr,
                            attitude="csv")
