"""Inside the QGIS desktop (``qgis --code``): install the plugin zip as the GUI does.

Run by tests/qgis/test_desktop.py under Xvfb. Calls the Plugin Manager's own
``installFromZipFile`` on ``$AERIAL_LDP_TEST_ZIP``, writes what QGIS then sees
(active plugins, the provider's algorithms, the install folder) as JSON to
``$AERIAL_LDP_TEST_RESULT`` and leaves at once: the installer may be inside a
nested event loop (its repository check), which ``quit()`` would not end.
"""

import json
import os
import traceback

from qgis.PyQt.QtCore import QTimer


def _install():
    out = {}
    try:
        import pyplugin_installer
        import qgis.utils
        from qgis.core import QgsApplication

        pyplugin_installer.instance().installFromZipFile(os.environ["AERIAL_LDP_TEST_ZIP"])
        provider = QgsApplication.processingRegistry().providerById("aerial_ldp")
        out = {"active": "aerial_ldp_qgis" in qgis.utils.active_plugins,
               "algorithms": sorted(a.id() for a in provider.algorithms()) if provider else None,
               "plugin_dir": qgis.utils.pluginDirectory("aerial_ldp_qgis")}
    except Exception:  # noqa: BLE001 - reported to the test
        out["error"] = traceback.format_exc()
    with open(os.environ["AERIAL_LDP_TEST_RESULT"], "w") as f:
        json.dump(out, f)
    os._exit(0)


QTimer.singleShot(1000, _install)
