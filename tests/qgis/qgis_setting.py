"""The provider's 'aerial-ldp executable' setting wins over $AERIAL_LDP_EXE and PATH.

``qgis_setting.py PLUGIN_DIR GOOD_EXE NOT_EXECUTABLE PARAMS_JSON`` (run by
tests/qgis/test_provider.py under ``/usr/bin/python3``). Prints one JSON object.
"""

from __future__ import annotations

import json
import sys

from qgis.core import (QgsApplication, QgsProcessingContext, QgsProcessingException,
                       QgsProcessingFeedback)
from qgis_boot import start


def main(plugin_dir: str, good: str, not_executable: str, params_json: str) -> int:
    app, _provider = start(plugin_dir)
    from processing.core.ProcessingConfig import ProcessingConfig

    from aerial_ldp_qgis.algorithms import SETTING_EXE

    group = ProcessingConfig.settings[SETTING_EXE].group
    outcome = {"group": group}
    for label, value in (("bad", not_executable), ("good", good)):
        ProcessingConfig.setSettingValue(SETTING_EXE, value)
        algorithm = QgsApplication.processingRegistry().createAlgorithmById(
            "aerial_ldp:report")
        feedback = QgsProcessingFeedback()
        try:
            results, ok = algorithm.run(json.loads(params_json), QgsProcessingContext(), feedback,
                                        {}, False)
            outcome[label] = {"ok": ok, "report": results.get("REPORT")}
        except QgsProcessingException as error:
            outcome[label] = {"error": str(error)}
        outcome[label]["log"] = feedback.textLog()
    print(json.dumps(outcome))
    app.exitQgis()
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:5]))
