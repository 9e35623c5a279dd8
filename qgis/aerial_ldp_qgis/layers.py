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
    QgsTextFormat,
    QgsVectorLayerSimpleLabeling,
)
from qgis.PyQt.QtGui import QColor

ORTHO_GROUP = "aerial_ldp orthos"
FOOTPRINT_COLOR = "#e31a1c"

# Processing keeps only a C++ pointer to a post-processor: the Python object must outlive it
_KEEP: list = []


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


def _move(layer, context, group_name: str | None, index: int = 0) -> None:
    """Move ``layer``'s node into ``group_name`` (created at the top) or to the top."""
    root = _project(context).layerTreeRoot()
    node = root.findLayer(layer.id())
    if node is None:
        return
    parent = root
    if group_name:
        parent = root.findGroup(group_name) or root.insertGroup(0, group_name)
    clone = node.clone()
    parent.insertChildNode(index, clone)
    node.parent().removeChildNode(node)


class OrthoGroup(QgsProcessingLayerPostProcessorInterface):
    """Puts an ortho into the 'aerial_ldp orthos' group, collapsed."""

    def postProcessLayer(self, layer, context, feedback):
        _move(layer, context, ORTHO_GROUP)
        group = _project(context).layerTreeRoot().findGroup(ORTHO_GROUP)
        if group is not None:
            group.setExpanded(False)


class FootprintStyle(QgsProcessingLayerPostProcessorInterface):
    """Footprints as red outlines labelled with the frame name, on top of the orthos."""

    def postProcessLayer(self, layer, context, feedback):
        symbol = QgsFillSymbol.createSimple({
            "color": "227,26,28,40", "outline_color": FOOTPRINT_COLOR,
            "outline_width": "0.6", "outline_style": "solid"})
        layer.setRenderer(QgsSingleSymbolRenderer(symbol))
        labels = QgsPalLayerSettings()
        labels.fieldName = "frame"
        text = QgsTextFormat()
        text.setColor(QColor(FOOTPRINT_COLOR))
        text.setSize(9)
        labels.setFormat(text)
        layer.setLabeling(QgsVectorLayerSimpleLabeling(labels))
        layer.setLabelsEnabled(True)
        layer.triggerRepaint()
        _move(layer, context, None, index=0)


class LandmarkStyle(QgsProcessingLayerPostProcessorInterface):
    """Landmarks as small yellow crosses."""

    def postProcessLayer(self, layer, context, feedback):
        symbol = QgsMarkerSymbol.createSimple({"name": "cross2", "color": "255,221,0",
                                               "size": "2.4"})
        layer.setRenderer(QgsSingleSymbolRenderer(symbol))
        layer.triggerRepaint()
