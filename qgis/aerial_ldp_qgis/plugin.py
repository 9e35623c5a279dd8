"""Plugin entry: registers the Processing provider (desktop and ``qgis_process``)."""

from __future__ import annotations

from qgis.core import QgsApplication

from .provider import AerialLdpProvider


class AerialLdpPlugin:
    def __init__(self, iface=None):
        self.iface = iface
        self.provider = None

    def initProcessing(self):
        # qgis_process calls only this; the desktop calls initGui, which calls this
        if self.provider is None:
            self.provider = AerialLdpProvider()
            QgsApplication.processingRegistry().addProvider(self.provider)

    def initGui(self):
        self.initProcessing()

    def unload(self):
        if self.provider is not None:
            QgsApplication.processingRegistry().removeProvider(self.provider)
            self.provider = None
