"""EXIF and XMP metadata of a frame straight from the camera (JPEG / TIFF).

Pillow reads the EXIF IFDs (IFD0, the Exif IFD, the GPS IFD); the XMP packet
(an XML document in a JPEG APP1 segment, or TIFF tag 700) is parsed with the
standard library. A TIFF written by GDAL (``gdal_translate`` of a camera
JPEG, a frame resampled with rasterio) keeps the camera's EXIF as
``EXIF_<Name>`` items of its GDAL_METADATA tag (42112) instead of EXIF IFDs;
those items are read too, into the same dictionaries, where no IFD gives the
tag. Nothing here interprets the values: the camera and navigation readers
do (``aerial_ldp.io.camera_file``, ``aerial_ldp.io.navigation``).
"""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from aerial_ldp.errors import DataFileError

__all__ = ["ImageMetadata", "read_metadata", "XMP_NAMESPACES", "exif_float", "exif_dms"]

#: XMP namespaces read, by the prefix used in this package's messages and docs.
XMP_NAMESPACES = {
    "drone-dji": "http://www.dji.com/drone-dji/1.0/",
    "Camera": "http://pix4d.com/camera/1.0/",
    "tiff": "http://ns.adobe.com/tiff/1.0/",
    "exif": "http://ns.adobe.com/exif/1.0/",
}
_PREFIX_OF = {uri: prefix for prefix, uri in XMP_NAMESPACES.items()}
_TIFF_XMP_TAG = 700
_GDAL_METADATA_TAG = 42112
# GDAL's EXIF item names that are not Pillow's names of the same tag
_GDAL_NAME_ALIASES = {"PixelXDimension": "ExifImageWidth", "PixelYDimension": "ExifImageHeight"}


def exif_float(value) -> float:
    """A float from an EXIF RATIONAL (Pillow's ``IFDRational`` or a (num, den) pair) or number."""
    if isinstance(value, tuple) and len(value) == 2:
        return float(value[0]) / float(value[1])
    return float(value)


def exif_dms(value) -> float:
    """Decimal degrees from EXIF's (degrees, minutes, seconds) rationals."""
    d, m, s = (exif_float(v) for v in value)
    return d + m / 60.0 + s / 3600.0


@dataclass(frozen=True)
class ImageMetadata:
    """EXIF and XMP of one image.

    Attributes
    ----------
    path : str
    width, height : int
        Stored pixel size (before any EXIF orientation is applied).
    exif : dict
        IFD0 and Exif IFD tags by Pillow's name (``"FocalLength"``, ``"Make"``...).
    gps : dict
        GPS IFD tags by name (``"GPSLatitude"``...).
    xmp : dict
        XMP properties as ``"prefix:Name" -> str`` for the namespaces of
        :data:`XMP_NAMESPACES` (attributes and simple elements alike).
    from_gdal : frozenset of str
        The ``exif`` and ``gps`` names read from a GDAL_METADATA tag, whose
        rationals GDAL printed with 6 significant digits.
    """

    path: str
    width: int
    height: int
    exif: dict = field(default_factory=dict)
    gps: dict = field(default_factory=dict)
    xmp: dict = field(default_factory=dict)
    from_gdal: frozenset = frozenset()

    @property
    def orientation(self) -> int:
        """EXIF Orientation (1 = stored as seen; 1 when absent)."""
        return int(self.exif.get("Orientation", 1) or 1)


def _parse_xmp(packet: bytes, path: str) -> dict[str, str]:
    text = packet.decode("utf-8", errors="replace").strip("\x00 \n\r\t")
    start = text.find("<x:xmpmeta")
    if start < 0:
        start = text.find("<rdf:RDF")
    end_tag = "</x:xmpmeta>" if text.startswith("<x:xmpmeta", start) else "</rdf:RDF>"
    end = text.find(end_tag, start)
    if start < 0 or end < 0:
        raise DataFileError(f"`{path}`: the XMP packet has no x:xmpmeta / rdf:RDF element")
    try:
        root = ET.fromstring(text[start:end + len(end_tag)])
    except ET.ParseError as error:
        raise DataFileError(f"`{path}`: the XMP packet is not valid XML: {error}") from error
    out: dict[str, str] = {}

    def put(qname: str, value: str) -> None:
        if qname.startswith("{"):
            uri, _, local = qname[1:].partition("}")
            prefix = _PREFIX_OF.get(uri)
            if prefix is not None:
                out.setdefault(f"{prefix}:{local}", value.strip())

    for element in root.iter():
        for key, value in element.attrib.items():
            put(key, value)
        if len(element) == 0 and element.text and element.text.strip():
            put(element.tag, element.text)
    return out


def _gdal_value(text: str):
    """A value as GDAL prints an EXIF tag: ``(8.8)`` rationals (space-separated
    when several), ``0x00 0x03`` bytes, integers, or an ASCII string."""
    tokens = text.split()
    if tokens and all(t.startswith("(") and t.endswith(")") for t in tokens):
        try:
            values = tuple(float(t[1:-1]) for t in tokens)
        except ValueError:
            return text
        return values if len(values) > 1 else values[0]
    if tokens and all(t.lower().startswith("0x") for t in tokens):
        try:
            return bytes(int(t, 16) for t in tokens)
        except ValueError:
            return text
    try:
        values = tuple(int(t) for t in tokens)
    except ValueError:
        return text
    if not values:
        return text
    return values if len(values) > 1 else values[0]


def _gdal_exif(xml_text, path: str) -> tuple[dict, dict]:
    """(exif, gps) from the ``EXIF_*`` dataset items of a GDAL_METADATA tag."""
    from PIL import ExifTags

    if isinstance(xml_text, bytes):
        xml_text = xml_text.decode("utf-8", errors="replace")
    try:
        root = ET.fromstring(str(xml_text).strip("\x00 \n"))
    except ET.ParseError as error:
        raise DataFileError(f"`{path}`: the GDAL_METADATA tag is not valid XML: {error}") from error
    gps_names = set(ExifTags.GPSTAGS.values())
    exif: dict = {}
    gps: dict = {}
    for item in root.iter("Item"):
        name = item.get("name", "")
        # band items (``sample``) and other domains are not the camera's EXIF
        if not name.startswith("EXIF_") or item.get("sample") or item.get("domain"):
            continue
        name = _GDAL_NAME_ALIASES.get(name[5:], name[5:])
        value = _gdal_value(item.text or "")
        (gps if name in gps_names else exif)[name] = value
    return exif, gps


def read_metadata(path: str | os.PathLike) -> ImageMetadata:
    """EXIF and XMP of a JPEG or TIFF frame.

    Raises
    ------
    DataFileError
        The file is missing or not an image Pillow can open, or its XMP is
        malformed.
    """
    from PIL import ExifTags, Image, UnidentifiedImageError

    path = Path(path)
    try:
        with Image.open(path) as im:
            width, height = im.size
            raw = im.getexif()
            # a TIFF's sub-IFDs are read from the open file
            exif = {ExifTags.TAGS.get(k, str(k)): v for k, v in raw.items()}
            exif.update({ExifTags.TAGS.get(k, str(k)): v
                         for k, v in raw.get_ifd(ExifTags.IFD.Exif).items()})
            gps = {ExifTags.GPSTAGS.get(k, str(k)): v
                   for k, v in raw.get_ifd(ExifTags.IFD.GPSInfo).items()}
            xmp_packet = im.info.get("xmp")
            gdal_metadata = None
            if hasattr(im, "tag_v2"):
                if xmp_packet is None:
                    xmp_packet = im.tag_v2.get(_TIFF_XMP_TAG)
                gdal_metadata = im.tag_v2.get(_GDAL_METADATA_TAG)
    except FileNotFoundError as error:
        raise DataFileError(f"image `{path}` does not exist") from error
    except (UnidentifiedImageError, OSError, ValueError) as error:
        raise DataFileError(f"image `{path}` cannot be read: {error}") from error
    from_gdal = frozenset()
    if gdal_metadata:
        gdal_exif, gdal_gps = _gdal_exif(gdal_metadata, str(path))
        from_gdal = frozenset((set(gdal_exif) - set(exif)) | (set(gdal_gps) - set(gps)))
        exif = {**gdal_exif, **exif}
        gps = {**gdal_gps, **gps}
    xmp = {}
    if xmp_packet:
        if isinstance(xmp_packet, str):
            xmp_packet = xmp_packet.encode()
        xmp = _parse_xmp(bytes(xmp_packet), str(path))
    return ImageMetadata(str(path), int(width), int(height), exif, gps, xmp, from_gdal)
