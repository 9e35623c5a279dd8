"""The QGIS desktop after aerial_ldp:georeference, as a PNG (docs/img/qgis_footprints.png).

Run from the repository root with the project's virtualenv::

    .venv/bin/python qgis/screenshot.py [OUT.png]

It synthesizes a small world and a 5-frame flight with ``aerial-ldp`` (in a
temporary directory), then starts the real QGIS desktop under Xvfb
(``xvfb-run qgis --code qgis/screenshot.py``) on a fresh profile with the plugin
enabled. Inside QGIS this same file runs the algorithm through
``processing.runAndLoadResults`` -- so the layers are loaded by the plugin's own
post-processors, exactly as after pressing Run in the dialog -- adds the world
orthophoto underneath, zooms to the footprints and grabs the main window.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

# inside QGIS (``--code``) the file is exec'd without a __file__; only drive() needs it
REPO = Path(globals().get("__file__", ".")).resolve().parents[1]
DEFAULT_PNG = REPO / "docs" / "img" / "qgis_footprints.png"
ENV_DATA, ENV_PNG = "AERIAL_LDP_SHOT_DATA", "AERIAL_LDP_SHOT_PNG"
TIMEOUT_S = 300


def _in_qgis() -> bool:
    try:
        from qgis.utils import iface
    except ImportError:
        return False
    return iface is not None


def drive(png: Path) -> int:
    """Outside QGIS: make the data, run the desktop under Xvfb, check the PNG appeared."""
    exe = str(Path(sys.executable).with_name("aerial-ldp"))
    with tempfile.TemporaryDirectory(prefix="aerial_ldp_shot_") as tmp:
        data = Path(tmp)
        for args in (["synth", "world", "world", "--size-m", "2400", "1400", "--gsd-m", "0.5"],
                     ["landmarks", "world/ortho.tif", "--dem", "world/dem.tif", "--out",
                      "db/landmarks.geojson", "--count", "100"],
                     ["synth", "flight", "world", "flight", "--frames", "5", "--size-px", "1000"]):
            subprocess.run([exe, *args], cwd=data, check=True)
        profile = data / "profile"
        env = {**os.environ, "QGIS_PLUGINPATH": str(REPO / "qgis"), "AERIAL_LDP_EXE": exe,
               ENV_DATA: str(data), ENV_PNG: str(png.resolve()),
               "QGIS_CUSTOM_CONFIG_PATH": str(profile)}
        env.pop("QT_QPA_PLATFORM", None)
        subprocess.run(["qgis_process.bin", "plugins", "enable", "aerial_ldp_qgis"],
                       env={**env, "QT_QPA_PLATFORM": "offscreen"}, check=True,
                       capture_output=True)
        png.parent.mkdir(parents=True, exist_ok=True)
        if png.exists():
            png.unlink()
        desktop = subprocess.Popen(
            ["xvfb-run", "-a", "-s", "-screen 0 1600x1000x24", "qgis.bin", "--nologo",
             "--noversioncheck", "--profiles-path", str(profile),
             "--code", str(Path(__file__).resolve())], env=env, start_new_session=True)
        try:
            desktop.wait(TIMEOUT_S)
        except subprocess.TimeoutExpired:
            # a modal dialog nobody can click: stop xvfb-run, Xvfb and QGIS together
            os.killpg(desktop.pid, signal.SIGKILL)
            desktop.wait()
            print(f"QGIS did not finish within {TIMEOUT_S} s", file=sys.stderr)
            return 1
    if not png.exists():
        print(f"QGIS did not write {png}", file=sys.stderr)
        return 1
    from PIL import Image

    # a 256-colour palette keeps the screenshot a few hundred kB in the repository
    Image.open(png).convert("RGB").quantize(256).save(png, optimize=True)
    print(png)
    return 0


def in_qgis() -> None:
    """Inside the desktop (``--code``): run, load, zoom, grab, quit."""
    import processing
    from qgis.core import (QgsCoordinateTransform, QgsProject, QgsRasterLayer,
                           QgsReferencedRectangle)
    from qgis.PyQt.QtCore import QTimer
    from qgis.PyQt.QtWidgets import QApplication
    from qgis.utils import iface, loadPlugin, plugins, startPlugin

    data = Path(os.environ[ENV_DATA])
    png = os.environ[ENV_PNG]
    if "aerial_ldp_qgis" not in plugins:
        loadPlugin("aerial_ldp_qgis")
        startPlugin("aerial_ldp_qgis")
    project = QgsProject.instance()
    world = QgsRasterLayer(str(data / "world" / "ortho.tif"), "world orthophoto")
    project.addMapLayer(world)
    frames = sorted(str(p) for p in (data / "flight").glob("frame_*.tif"))
    results = processing.runAndLoadResults("aerial_ldp:georeference", {
        "FRAMES": frames, "LANDMARKS": str(data / "db" / "landmarks.geojson"),
        "CAMERA": str(data / "flight" / "camera.json"), "NAV": str(data / "flight" / "nav.json"),
        "DEM": str(data / "world" / "dem.tif"), "OUT": str(data / "georef")})
    # the world ortho at the bottom of the layer tree, below the frame orthos
    root = project.layerTreeRoot()
    node = root.findLayer(world.id())
    root.addChildNode(node.clone())
    root.removeChildNode(node)
    root.findGroup("aerial_ldp orthos").setExpanded(True)  # show the grouped orthos
    footprints = project.mapLayersByName("footprints")[0]
    canvas = iface.mapCanvas()
    iface.mainWindow().resize(1600, 1000)  # no window manager under Xvfb to maximize it
    print(f"aerial_ldp:georeference done={results['DONE']} failed={results['FAILED']}",
          flush=True)

    def zoom():
        # after the queued layer-loading events: the footprints (EPSG:4979) set the CRS
        project.setCrs(world.crs())
        canvas.setDestinationCrs(world.crs())
        extent = QgsCoordinateTransform(footprints.crs(), world.crs(),
                                        project).transformBoundingBox(footprints.extent())
        extent.scale(1.1)
        canvas.setExtent(QgsReferencedRectangle(extent, world.crs()))
        canvas.refresh()
        QTimer.singleShot(2000, grab)

    def grab():
        if canvas.isDrawing():
            QTimer.singleShot(500, grab)
            return
        QApplication.processEvents()
        iface.mainWindow().grab().save(png)
        project.setDirty(False)  # no "save the project?" question on the way out
        QTimer.singleShot(200, QApplication.instance().quit)

    QTimer.singleShot(2000, zoom)


def _guarded() -> None:
    # an error must end the desktop (with the traceback on stderr), never leave it waiting
    import traceback

    from qgis.PyQt.QtWidgets import QApplication

    try:
        in_qgis()
    except Exception:  # noqa: BLE001
        traceback.print_exc()
        sys.stderr.flush()
        QApplication.instance().quit()


if _in_qgis():
    from qgis.PyQt.QtCore import QTimer

    QTimer.singleShot(0, _guarded)
elif __name__ == "__main__":
    sys.exit(drive(Path(sys.argv[1]) if len(sys.argv) > 1 else DEFAULT_PNG))
