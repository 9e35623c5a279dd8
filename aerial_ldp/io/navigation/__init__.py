"""The navigation of a flight: the one reader of the frames' priors, from every source users have.

nav.json, ODM geo.txt, a CSV with a header (Orthority's exterior parameters),
or the EXIF GPS + XMP attitude of the frames.
Every reader returns a :class:`Navigation`: per frame a position in the
source's CRS, an attitude (heading, pitch, roll in this package's convention,
degrees) and accuracies where the source gives them; :meth:`Navigation.entries`
converts them into the solving frame (``NavPrior.from_nav`` entries with the
centre in the frame's CRS, heights ellipsoidal unless that CRS is compound).

References
----------
Fischler & Bolles (1981), Sec. IV.E (a navigation prior of every frame).

One module per source, each with its units and conventions in its docstring
(docs/inputs.md, "Navigation sources", for users):

* ``nav_json``: this package's ``nav.json`` (:func:`read_nav_json`);
* ``geo_txt``: OpenDroneMap's ``geo.txt`` and CSVs of its layout
  (:func:`read_geo_txt`);
* ``nav_csv``: a CSV whose header names its columns, Orthority's
  exterior-parameter CSV (:func:`read_nav_csv`);
* ``exif_nav``: the EXIF GPS and XMP attitude of the frames
  (:func:`read_exif_nav`);

and the records every reader returns in ``records`` (:class:`Navigation`),
the height references (ellipsoidal or a vertical CRS) in ``heights``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from aerial_ldp.errors import InputError
from aerial_ldp.io.navigation.exif_nav import ATTITUDE_SOURCES, read_exif_nav
from aerial_ldp.io.navigation.geo_txt import read_geo_txt
from aerial_ldp.io.navigation.heights import HEIGHT_REFERENCES, vertical_crs, with_heights
from aerial_ldp.io.navigation.nav_csv import is_nav_csv, read_nav_csv
from aerial_ldp.io.navigation.nav_json import read_nav_json
from aerial_ldp.io.navigation.records import Navigation, frame_name

__all__ = ["Navigation", "read_nav", "read_geo_txt", "read_nav_csv", "read_nav_json", "read_exif_nav", "frame_name",
           "HEIGHT_REFERENCES", "ATTITUDE_SOURCES"]


# a frame given as the navigation: its EXIF is read without --nav
_IMAGE_SUFFIXES = {".tif", ".tiff", ".jpg", ".jpeg", ".png", ".dng", ".jp2"}


def read_nav(nav=None, frames=(), *, height_reference: str | None = None,
             attitude: str = "gimbal", crs=None) -> Navigation:
    """The navigation of a batch from whichever source the user has.

    Parameters
    ----------
    nav : path or None
        ``.json``: :func:`read_nav_json`; ``.txt`` / ``.csv``: :func:`read_nav_csv`
        when its first line is a header naming a frame and a position column,
        else :func:`read_geo_txt`; None: the EXIF GPS and XMP attitude of
        ``frames`` (:func:`read_exif_nav`).
    frames : sequence of path
        The frames (only read when ``nav`` is None).
    height_reference : str, optional
        ``"ellipsoidal"`` or a vertical CRS: how the source's heights are to
        be read (see :func:`read_exif_nav`). For a nav.json / geo.txt whose
        CRS is 2-D it puts that vertical CRS under the heights; for one whose
        CRS already states its heights, it is an error (two statements).
    attitude : {"gimbal", "body"}
        For the EXIF source only; anything but the default with a nav file
        is an error.
    crs : CRS-like, optional
        The CRS of a CSV's positions when no ``.prj`` lies beside it
        (:func:`read_nav_csv`); the other sources state their own, and
        giving one for them is an error.
    """
    if nav is None:
        if crs is not None:
            raise InputError(f"the navigation CRS {crs!r} (`--nav-crs`) applies to a CSV "
                             "navigation file; EXIF positions are WGS 84")
        return read_exif_nav(frames, height_reference=height_reference, attitude=attitude)
    path = Path(nav)
    if path.suffix.lower() in _IMAGE_SUFFIXES:
        raise InputError(f"`{path}` is an image, not a navigation file (nav.json, ODM geo.txt "
                         "or a CSV): leave out --nav and the frames' own EXIF GPS and XMP "
                         "attitude are read")
    if attitude != "gimbal":
        raise InputError(f"`attitude` {attitude!r} applies to EXIF / XMP navigation, not to "
                         f"`{path}`")
    table_csv = path.suffix.lower() in {".txt", ".csv"} and path.is_file() and is_nav_csv(path)
    if crs is not None and not table_csv:
        raise InputError(f"the navigation CRS {crs!r} (`--nav-crs`) applies to a CSV with a "
                         f"header; `{path}` states its own CRS")
    if table_csv:
        table = read_nav_csv(path, crs=crs)
    elif path.suffix.lower() in {".txt", ".csv"}:
        table = read_geo_txt(path)
    else:
        table = read_nav_json(path)
    if height_reference is None:
        return table
    vertical = vertical_crs(height_reference, f"`{path}`")
    stated = len(table.crs.axis_info) == 3  # compound, or 3-D lon/lat/ellipsoidal height
    if stated and not (vertical is None and not table.crs.is_compound):
        raise InputError(f"`height_reference` {height_reference!r}: `{path}` already states its "
                         f"heights ({table.crs.name}); give one or the other")
    if stated:
        return table
    return dataclasses.replace(table, crs=with_heights(table.crs, vertical))
