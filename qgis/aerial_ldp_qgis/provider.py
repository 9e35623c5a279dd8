"""The Processing provider ``aerial_ldp``."""

from __future__ import annotations

import os

from qgis.core import QgsProcessingProvider
from qgis.PyQt.QtGui import QIcon

from .algorithms import PROVIDER_ID, SETTING_EXE, LandmarksAlgorithm, ReportAlgorithm
from .georeference import GeoreferenceAlgorithm

ALGORITHMS = (LandmarksAlgorithm, GeoreferenceAlgorithm, ReportAlgorithm)

ICON = os.path.join(os.path.dirname(__file__), "icon.png")


class AerialLdpProvider(QgsProcessingProvider):
    """Automatic georeferencing of aerial frames (RANSAC/LD, Fischler & Bolles 1981)."""

    def id(self):
        return PROVIDER_ID

    def name(self):
        return "aerial_ldp"

    def longName(self):
        return "aerial_ldp: automatic georeferencing of aerial frames (RANSAC/LD)"

    def icon(self):
        return QIcon(ICON)

    def load(self):
        try:
            from processing.core.ProcessingConfig import ProcessingConfig, Setting
        except ImportError:  # no Processing Python framework: settings are env-only
            pass
        else:
            ProcessingConfig.settingIcons[self.name()] = self.icon()
            ProcessingConfig.addSetting(Setting(
                self.name(), SETTING_EXE, "aerial-ldp executable (empty: $AERIAL_LDP_EXE, "
                "then PATH)", "", valuetype=Setting.FILE))
            ProcessingConfig.readSettings()
        self.refreshAlgorithms()
        return True

    def unload(self):
        try:
            from processing.core.ProcessingConfig import ProcessingConfig
        except ImportError:
            return
        ProcessingConfig.removeSetting(SETTING_EXE)

    def loadAlgorithms(self):
        for algorithm in ALGORITHMS:
            self.addAlgorithm(algorithm())
