"""Run aerial_ldp:georeference in QGIS's Python and cancel it after the first frame.

Run by ``tests/qgis/test_cancel.py`` with Debian's ``/usr/bin/python3`` (python3-qgis),
not by pytest: ``qgis_cancel.py PLUGIN_DIR PARAMS_JSON``. Cancelling is what the
desktop's Cancel button does: ``feedback.cancel()`` from another thread while the
algorithm runs. Prints one JSON object: the exception text, the log and the
moment of the cancel.
"""

from __future__ import annotations

import json
import sys
import threading
import time

from qgis.core import (QgsApplication, QgsProcessingContext, QgsProcessingException,
                       QgsProcessingFeedback)
from qgis_boot import start


def main(plugin_dir: str, params_json: str) -> int:
    app, _provider = start(plugin_dir)
    algorithm = QgsApplication.processingRegistry().createAlgorithmById("aerial_ldp:georeference")
    feedback = QgsProcessingFeedback()
    first_frame = threading.Event()
    feedback.progressChanged.connect(lambda p: p > 0 and first_frame.set())
    cancelled_at = []

    def cancel_after_first_frame():
        if first_frame.wait(120):
            cancelled_at.append(time.monotonic())
            feedback.cancel()

    threading.Thread(target=cancel_after_first_frame, daemon=True).start()
    context = QgsProcessingContext()
    error = None
    try:
        algorithm.run(json.loads(params_json), context, feedback, {}, False)
    except QgsProcessingException as e:
        error = str(e)
    returned_at = time.monotonic()
    print(json.dumps({"error": error, "log": feedback.textLog(), "cancelled": bool(cancelled_at),
                      "stop_s": returned_at - cancelled_at[0] if cancelled_at else None}))
    app.exitQgis()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
