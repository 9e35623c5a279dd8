"""Pack ``qgis/aerial_ldp_qgis/`` as the zip QGIS installs ("Install from ZIP").

Usage: ``python3 qgis/build_zip.py dist/aerial_ldp_qgis.zip`` (``make qgis-plugin``).
The zip has the one top folder QGIS expects, the plugin's name; compiled Python
caches are left out.
"""

from __future__ import annotations

import sys
import zipfile
from pathlib import Path

PLUGIN = Path(__file__).resolve().parent / "aerial_ldp_qgis"


def build(target: Path) -> Path:
    target.parent.mkdir(parents=True, exist_ok=True)
    files = sorted(p for p in PLUGIN.rglob("*")
                   if p.is_file() and "__pycache__" not in p.parts and p.suffix != ".pyc")
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as z:
        for path in files:
            z.write(path, f"{PLUGIN.name}/{path.relative_to(PLUGIN).as_posix()}")
    return target


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: build_zip.py OUT.zip")
    print(build(Path(sys.argv[1])))
