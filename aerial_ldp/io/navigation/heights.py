"""Height references of a navigation source: ellipsoidal, or orthometric in a vertical CRS."""

from __future__ import annotations

from pyproj import CRS
from pyproj.crs import CompoundCRS

from aerial_ldp.errors import InputError

__all__ = ["HEIGHT_REFERENCES", "WGS84_3D", "vertical_crs", "with_heights"]

#: ``height_reference`` values: ``"ellipsoidal"``, or a vertical CRS (e.g. ``"EPSG:5773"``,
#: EGM96) for orthometric heights, converted with the geoid grid if PROJ has it.
HEIGHT_REFERENCES = ("ellipsoidal", "EPSG:<vertical CRS code>")
#: Longitude, latitude and ellipsoidal height on WGS 84.
WGS84_3D = "EPSG:4979"


def vertical_crs(height_reference: str | None, where: str) -> CRS | None:
    """None for ellipsoidal heights, else the vertical CRS of orthometric ones."""
    if height_reference is None:
        return None
    if height_reference == "ellipsoidal":
        return None
    try:
        v = CRS.from_user_input(height_reference)
    except Exception as error:  # pyproj.exceptions.CRSError
        raise InputError(f"{where}: `height_reference` {height_reference!r} is neither "
                         f"'ellipsoidal' nor a vertical CRS: {error}") from error
    if not v.is_vertical:
        raise InputError(f"{where}: `height_reference` {height_reference!r} is not a vertical CRS")
    return v


def with_heights(horizontal: CRS, vertical: CRS | None) -> CRS:
    """``horizontal`` with ``vertical`` under its heights (a compound CRS); unchanged if None."""
    if vertical is None:
        return horizontal
    return CompoundCRS(f"{horizontal.name} + {vertical.name}", [horizontal, vertical])
