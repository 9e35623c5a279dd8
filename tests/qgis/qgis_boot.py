"""Start QGIS (no GUI) with Processing and the plugin's provider, for the scripts here.

The scripts ``qgis_*.py`` in this folder run under Debian's ``/usr/bin/python3``
(python3-qgis), never under pytest: the tests start them as subprocesses.
"""

from __future__ import annotations

import sys

from qgis.core import QgsApplication


def start(plugin_dir: str):
    """Return ``(app, provider)``; keep both alive while algorithms run."""
    app = QgsApplication([], False)
    app.initQgis()
    sys.path.append(QgsApplication.pkgDataPath() + "/python/plugins")
    from processing.core.Processing import Processing

    Processing.initialize()
    sys.path.insert(0, plugin_dir)
    from aerial_ldp_qgis.provider import AerialLdpProvider

    provider = AerialLdpProvider()
    QgsApplication.processingRegistry().addProvider(provider)
    return app, provider
