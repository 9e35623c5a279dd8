"""Write ``georeference_flight.model3`` with QGIS's own model serializer.

Run with QGIS's Python (Debian: ``/usr/bin/python3`` with ``python3-qgis``)::

    QT_QPA_PLATFORM=offscreen /usr/bin/python3 qgis/models/build_model.py [OUT.model3]

The model: landmarks (ortho + DEM -> database) -> georeference (frames +
camera + navigation + DEM -> poses, footprints, orthos) -> gdal:buildvirtualraster
of the orthos (a VRT mosaic). Writing it through ``QgsProcessingModelAlgorithm``
keeps the file in the exact format the QGIS version reads.
"""

from __future__ import annotations

import sys
from pathlib import Path

from qgis.core import (
    QgsApplication,
    QgsProcessing,
    QgsProcessingModelAlgorithm,
    QgsProcessingModelChildAlgorithm,
    QgsProcessingModelChildParameterSource as Source,
    QgsProcessingModelOutput,
    QgsProcessingModelParameter,
    QgsProcessingParameterFile,
    QgsProcessingParameterMultipleLayers,
    QgsProcessingParameterNumber,
    QgsProcessingParameterRasterLayer,
    QgsProcessingParameterString,
)
from qgis.PyQt.QtCore import QPointF

HERE = Path(__file__).resolve().parent
MODEL = HERE / "georeference_flight.model3"


def _input(model, definition, x, y):
    component = QgsProcessingModelParameter(definition.name())
    component.setPosition(QPointF(x, y))
    model.addModelParameter(definition, component)


def _output(child, output_name, model_name, description):
    out = QgsProcessingModelOutput(model_name, description)
    out.setChildOutputName(output_name)
    out.setChildId(child.childId())
    out.setMandatory(False)
    outputs = child.modelOutputs()
    outputs[model_name] = out
    child.setModelOutputs(outputs)


def _defaults(child):
    """The algorithm's default for every parameter the model does not wire (as the designer)."""
    algorithm = QgsApplication.processingRegistry().algorithmById(child.algorithmId())
    for definition in algorithm.parameterDefinitions():
        if definition.isDestination() or definition.name() in child.parameterSources():
            continue
        if definition.defaultValue() is not None:
            child.addParameterSources(definition.name(),
                                      [Source.fromStaticValue(definition.defaultValue())])


def build() -> QgsProcessingModelAlgorithm:
    # the georeference algorithm's own file filters (main() puts the plugin on the path)
    from aerial_ldp_qgis.georeference import CAMERA_FILES, NAV_FILES

    model = QgsProcessingModelAlgorithm("georeference_flight", "aerial_ldp")
    model.setHelpContent({
        "ALG_DESC": "Builds a landmark database from an orthophoto and a DEM, georeferences a "
                    "flight's frames against it (aerial_ldp:georeference) and mosaics the "
                    "orthorectified frames into a VRT (gdal:buildvirtualraster).",
        "ORTHO": "Georeferenced orthophoto the landmark chips are cut from.",
        "DEM": "DEM GeoTIFF: landmark heights, footprints and orthos.",
        "FRAMES": "Frame images; names (file stems) as in the navigation file.",
        "CAMERA": "Camera file of the frames (camera.json, OpenCV, COLMAP cameras.txt, "
                  "OpenSfM / ODM cameras.json or reconstruction.json, or a frame's EXIF).",
        "NAV": "Navigation prior of every frame (nav.json, ODM geo.txt / CSV); not set: the "
               "frames' own EXIF GPS and XMP attitude.",
        "HEIGHT_REFERENCE": "How navigation heights are read: 'ellipsoidal' or a vertical CRS "
                            "(required for EXIF altitudes above sea level).",
        "NAV_SIGMA_DEG": "Prior attitude accuracy (deg) where the navigation gives none "
                         "(DJI's EXIF gives none).",
        "COUNT": "Landmarks wanted.",
        "WORKERS": "Dask worker processes for the georeferencing.",
    })
    _input(model, QgsProcessingParameterRasterLayer("ORTHO", "Orthophoto"), 120, 60)
    _input(model, QgsProcessingParameterRasterLayer("DEM", "DEM"), 320, 60)
    _input(model, QgsProcessingParameterMultipleLayers("FRAMES", "Frames",
                                                       QgsProcessing.TypeFile), 520, 60)
    _input(model, QgsProcessingParameterFile("CAMERA", "Camera", fileFilter=CAMERA_FILES),
           720, 60)
    _input(model, QgsProcessingParameterFile("NAV", "Navigation", fileFilter=NAV_FILES,
                                             optional=True), 920, 60)
    _input(model, QgsProcessingParameterString("HEIGHT_REFERENCE", "Height reference",
                                               optional=True), 1520, 60)
    _input(model, QgsProcessingParameterNumber("NAV_SIGMA_DEG", "Prior attitude accuracy (deg)",
                                               QgsProcessingParameterNumber.Double,
                                               optional=True, minValue=0.0), 1720, 60)
    _input(model, QgsProcessingParameterNumber("COUNT", "Landmarks wanted",
                                               QgsProcessingParameterNumber.Integer, 100,
                                               minValue=1), 1120, 60)
    _input(model, QgsProcessingParameterNumber("WORKERS", "Workers",
                                               QgsProcessingParameterNumber.Integer, 1,
                                               minValue=1), 1320, 60)

    landmarks = QgsProcessingModelChildAlgorithm("aerial_ldp:landmarks")
    landmarks.setChildId("landmarks")
    landmarks.setDescription("Landmark database")
    landmarks.setPosition(QPointF(220, 220))
    landmarks.addParameterSources("ORTHO", [Source.fromModelParameter("ORTHO")])
    landmarks.addParameterSources("DEM", [Source.fromModelParameter("DEM")])
    landmarks.addParameterSources("COUNT", [Source.fromModelParameter("COUNT")])
    _output(landmarks, "OUT", "landmarks", "Landmark database")
    _defaults(landmarks)
    model.addChildAlgorithm(landmarks)

    georef = QgsProcessingModelChildAlgorithm("aerial_ldp:georeference")
    georef.setChildId("georeference")
    georef.setDescription("Georeference the frames")
    georef.setPosition(QPointF(620, 360))
    georef.addParameterSources("FRAMES", [Source.fromModelParameter("FRAMES")])
    georef.addParameterSources("LANDMARKS", [Source.fromChildOutput("landmarks", "OUT")])
    georef.addParameterSources("CAMERA", [Source.fromModelParameter("CAMERA")])
    georef.addParameterSources("NAV", [Source.fromModelParameter("NAV")])
    georef.addParameterSources("HEIGHT_REFERENCE", [Source.fromModelParameter("HEIGHT_REFERENCE")])
    georef.addParameterSources("NAV_SIGMA_DEG", [Source.fromModelParameter("NAV_SIGMA_DEG")])
    georef.addParameterSources("DEM", [Source.fromModelParameter("DEM")])
    georef.addParameterSources("WORKERS", [Source.fromModelParameter("WORKERS")])
    _output(georef, "OUT", "georef", "Georeference output folder")
    _defaults(georef)
    model.addChildAlgorithm(georef)

    mosaic = QgsProcessingModelChildAlgorithm("gdal:buildvirtualraster")
    mosaic.setChildId("mosaic")
    mosaic.setDescription("VRT mosaic of the orthos")
    mosaic.setPosition(QPointF(620, 520))
    mosaic.addParameterSources("INPUT", [Source.fromChildOutput("georeference",
                                                                "ORTHO_LAYERS")])
    # one mosaic band set, not a band per ortho (the algorithm's default is SEPARATE=true)
    mosaic.addParameterSources("SEPARATE", [Source.fromStaticValue(False)])
    _output(mosaic, "OUTPUT", "mosaic", "Ortho mosaic (VRT)")
    _defaults(mosaic)
    model.addChildAlgorithm(mosaic)
    return model


def main(target: Path = MODEL) -> int:
    app = QgsApplication([], False)
    app.initQgis()
    sys.path.append(QgsApplication.pkgDataPath() + "/python/plugins")
    from processing.core.Processing import Processing

    Processing.initialize()
    sys.path.insert(0, str(HERE.parent))
    from aerial_ldp_qgis.provider import AerialLdpProvider

    provider = AerialLdpProvider()
    QgsApplication.processingRegistry().addProvider(provider)
    model = build()
    valid, issues = model.validate()
    if not valid:
        print("model does not validate:", "; ".join(issues), file=sys.stderr)
        return 1
    if not model.toFile(str(target)):
        print(f"could not write {target}", file=sys.stderr)
        return 1
    print(target)
    return 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1]) if len(sys.argv) > 1 else MODEL))
