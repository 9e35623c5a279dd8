"""Loading the outputs in the QGIS desktop: styled footprints above grouped orthos.

Processing loads the layers registered with
``QgsProcessingContext.addLayerToLoadOnCompletion`` once the algorithm has
finished (in the desktop only; ``qgis_process`` ignores them) and then calls
each layer's post-processor in the main thread, where the layer tree and the
renderers may be touched.
"""

from __future__ import annotations

from qgis.core import (
    QgsFillSymbol,
    QgsMarkerSymbol,
    QgsPalLayerSettings,
    QgsProcessingContext,
    QgsProcessingLayerPostProcessorInterface,
    QgsProject,
    QgsSingleSymbolRenderer,
    QgsTextBufferSettings,
    QgsTextFormat,
    QgsVectorLayerSimpleLabeling,
)
from qgis.PyQt.QtGui import QColor

ORTHO_GROUP = "aerial_ldp orthos"
FOOTPRINT_COLOR = "#e31a1c"

# Processing keeps only a C++ pointer to a post-processor: the Python object must outlive it
_KEEP: list = []
# footprint layers styled so far: the ortho group goes below them, whichever loads first
_FOOTPRINT_IDS: set[str] = set()


def load_on_completion(context: QgsProcessingContext, path: str, name: str, output: str,
                       post: QgsProcessingLayerPostProcessorInterface | None = None) -> None:
    details = QgsProcessingContext.LayerDetails(name, context.project(), output)
    details.forceName = True
    if post is not None:
        _KEEP.append(post)
        details.setPostProcessor(post)
    context.addLayerToLoadOnCompletion(path, details)


def _project(context) -> QgsProject:
    return context.project() or QgsProject.instance()


def _move(layer, context, group_name: str | None, index: int = 0):
    """Move ``layer``'s node into ``group_name`` (created at the top) or to the top."""
    root = _project(context).layerTreeRoot()
    node = root.findLayer(layer.id())
    if node is None:
        return None
    parent = root
    if group_name:
        parent = root.findGroup(group_name) or root.insertGroup(_below_footprints(root),
                                                                group_name)
    clone = node.clone()
    parent.insertChildNode(index, clone)
    node.parent().removeChildNode(node)
    return clone


def _below_footprints(root) -> int:
    for i, child in enumerate(root.children()):
        if getattr(child, "layerId", lambda: None)() in _FOOTPRINT_IDS:
            return i + 1
    return 0


class OrthoGroup(QgsProcessingLayerPostProcessorInterface):
    """Puts an ortho into the 'aerial_ldp orthos' group, collapsed."""

    def postProcessLayer(self, layer, context, feedback):
        node = _move(layer, context, ORTHO_GROUP)
        if node is not None:
            node.setExpanded(False)  # no grey-ramp legend per frame
        group = _project(context).layerTreeRoot().findGroup(ORTHO_GROUP)
        if group is not None:
            group.setExpanded(False)


class FootprintStyle(QgsProcessingLayerPostProcessorInterface):
    """Footprints as red outlines labelled with the frame name, on top of the orthos."""

    def postProcessLayer(self, layer, context, feedback):
        symbol = QgsFillSymbol.createSimple({
            "color": "227,26,28,25", "outline_color": FOOTPRINT_COLOR,
            "outline_width": "0.7", "outline_style": "solid"})
        layer.setRenderer(QgsSingleSymbolRenderer(symbol))
        labels = QgsPalLayerSettings()
        labels.fieldName = "frame"
        text = QgsTextFormat()
        text.setColor(QColor(FOOTPRINT_COLOR))
        text.setSize(9)
        halo = QgsTextBufferSettings()
        halo.setEnabled(True)
        halo.setSize(0.8)
        halo.setColor(QColor("white"))
        text.setBuffer(halo)
        labels.setFormat(text)
        layer.setLabeling(QgsVectorLayerSimpleLabeling(labels))
        layer.setLabelsEnabled(True)
        layer.triggerRepaint()
        _FOOTPRINT_IDS.add(layer.id())
        _move(layer, context, None, index=0)


class LandmarkStyle(QgsProcessingLayerPostProcessorInterface):
    """Landmarks as small yellow crosses."""

    def postProcessLayer(self, layer, context, feedback):
        symbol = QgsMarkerSymbol.createSimple({"name": "cross2", "color": "255,221,0",
                                               "size": "2.4"})
        layer.setRenderer(QgsSingleSymbolRenderer(symbol))
        layer.triggerRepaint()
