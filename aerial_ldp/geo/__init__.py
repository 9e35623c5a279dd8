"""Geodesy: CRS handling, the local ENU solving frame, georeferencing outputs."""

from aerial_ldp.geo.frame import LocalFrame

__all__ = ["LocalFrame"]
