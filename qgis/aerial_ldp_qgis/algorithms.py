"""The Processing algorithms' common base, and ``landmarks`` and ``report``
(``georeference``: :mod:`.georeference`).

Each one builds the ``aerial-ldp`` command line from its parameters (a
parameter is named as the CLI option, upper case: ``--nav`` -> ``NAV``), runs
it (:mod:`.runner`) and declares the command's files as Processing outputs, so
that a model can chain them. Nothing here imports ``aerial_ldp``.
"""

from __future__ import annotations

import json
import os

from qgis.core import (
    QgsProcessing,
    QgsProcessingAlgorithm,
    QgsProcessingException,
    QgsProcessingOutputHtml,
    QgsProcessingOutputNumber,
    QgsProcessingOutputVectorLayer,
    QgsProcessingParameterDefinition,
    QgsProcessingParameterFile,
    QgsProcessingParameterFileDestination,
    QgsProcessingParameterNumber,
    QgsProcessingParameterRasterLayer,
    QgsProcessingParameterString,
)

from . import layers, runner

PROVIDER_ID = "aerial_ldp"
SETTING_EXE = "AERIAL_LDP_EXE"


def executable_setting() -> str | None:
    """The provider's 'aerial-ldp executable' setting (desktop), if any."""
    try:
        from processing.core.ProcessingConfig import ProcessingConfig
    except ImportError:  # the Processing framework's Python is not loaded
        return None
    value = ProcessingConfig.getSetting(SETTING_EXE)
    return str(value) if value else None


def _help(text: str, parameter, advanced: bool = False):
    parameter.setHelp(text)
    if advanced:
        parameter.setFlags(parameter.flags() | QgsProcessingParameterDefinition.FlagAdvanced)
    return parameter


INT, DOUBLE = QgsProcessingParameterNumber.Integer, QgsProcessingParameterNumber.Double


def _number(name, label, kind, default=None, *, help, advanced=False, **kwargs):
    return _help(help, QgsProcessingParameterNumber(name, label, kind, default, **kwargs),
                 advanced)


class AerialLdpAlgorithm(QgsProcessingAlgorithm):
    """Shared plumbing: find and run the executable, turn its failure into an exception."""

    NAME = ""
    DISPLAY = ""
    SHORT_HELP = ""

    def name(self):
        return self.NAME

    def displayName(self):
        return self.DISPLAY

    def shortHelpString(self):
        return self.SHORT_HELP

    def createInstance(self):
        return type(self)()

    def flags(self):
        # the work happens in a child process: a cancel is honoured at once
        return super().flags() | QgsProcessingAlgorithm.FlagCanCancel

    def _run(self, args, feedback, on_item=None) -> runner.RunResult:
        try:
            exe = runner.find_executable(executable_setting())
            return runner.run(args, feedback, exe=exe, on_item=on_item)
        except runner.RunError as error:
            raise QgsProcessingException(str(error)) from error
        except runner.Cancelled as error:
            raise QgsProcessingException(f"{self.displayName()} was cancelled") from error

    def _raster_path(self, parameters, name, context, *, required=True) -> str | None:
        """A raster parameter as a local GDAL file (the command reads files, not layers)."""
        layer = self.parameterAsRasterLayer(parameters, name, context)
        if layer is None:
            if required:
                raise QgsProcessingException(f"{name}: no raster given")
            return None
        path = layer.source().split("|")[0]
        if layer.providerType() != "gdal" or not os.path.isfile(path):
            raise QgsProcessingException(f"{name}: {layer.source()!r} is not a local raster file "
                                         "(aerial-ldp reads GeoTIFF files)")
        return path

    def _file(self, parameters, name, context) -> str | None:
        value = self.parameterAsFile(parameters, name, context)
        return value or None


class LandmarksAlgorithm(AerialLdpAlgorithm):
    NAME = "landmarks"
    DISPLAY = "Build a landmark database (ortho + DEM)"
    SHORT_HELP = (
        "Selects textured, unambiguous landmarks in a georeferenced orthophoto and writes a "
        "landmark database: OUT.geojson (points with ground heights from the DEM) and "
        "OUT.chips.npz beside it (the image chips). Runs <code>aerial-ldp landmarks</code>.")

    def initAlgorithm(self, config=None):
        add = self.addParameter
        add(_help("Georeferenced orthophoto (GeoTIFF) the chips are cut from; the database "
                  "keeps its CRS.", QgsProcessingParameterRasterLayer("ORTHO", "Orthophoto")))
        add(_help("DEM GeoTIFF (any CRS) for the landmark heights (bilinear). Without it, give "
                  "HEIGHT.", QgsProcessingParameterRasterLayer("DEM", "DEM", optional=True)))
        add(_number("HEIGHT", "Terrain height without a DEM (m)", DOUBLE, optional=True,
                    help="Flat terrain height (m) when there is no DEM."))
        add(_number("COUNT", "Landmarks wanted", INT, 100, minValue=1,
                    help="Number of landmarks wanted."))
        add(_number("FRAME_GSD_M", "Frames' GSD (m)", DOUBLE, optional=True, minValue=0.001,
                    help="The GSD the aerial frames will have (m, at their centre). Chip size, "
                         "feature patch and spacing, stated for frames of the ortho's pixel, "
                         "are scaled by it over the ortho's pixel: a UAV frame finer than the "
                         "ortho gets smaller, denser landmarks. Empty: the ortho's pixel."))
        add(_number("DEM_NODATA", "DEM nodata value", DOUBLE, optional=True, advanced=True,
                    help="The DEM value meaning 'no height', for a DEM file that tags none."))
        add(_help("The ortho's value meaning no data (every band at it), e.g. 0 for a mosaic's "
                  "black collar; 'none': every pixel is data. Empty: the file's; an ortho "
                  "that tags none and has no mask is refused when a collar of 0 or 255 "
                  "surrounds its data.",
                  QgsProcessingParameterString("ORTHO_NODATA", "Ortho nodata value",
                                               optional=True), advanced=True))
        add(_number("CHIP_PX", "Chip size (px)", INT, 129, minValue=3, advanced=True,
                    help="Chip side in ortho pixels (odd)."))
        add(_number("FEATURE_PX", "Feature patch (px)", INT, 41, minValue=3, advanced=True,
                    help="Side of the patch tested for texture, uniqueness and relief (ortho "
                         "pixels, at most the chip size)."))
        add(_number("MIN_DISTANCE_PX", "Minimum spacing (px)", INT, 40, minValue=1,
                    advanced=True, help="Minimum spacing of landmarks (ortho pixels)."))
        add(_number("MAX_RELIEF_M", "Maximum relief (m)", DOUBLE, optional=True, minValue=0.01,
                    advanced=True,
                    help="Largest departure of the terrain from a plane over the feature patch "
                         "(roof edges, walls); empty: 3 ortho pixels. A UAV ortho on a "
                         "photogrammetric DSM may need more (the log says which rule left the "
                         "database short)."))
        add(_number("RELIEF_FILL", "Relief fill", DOUBLE, 1.0, minValue=1.0, advanced=True,
                    help="When fewer landmarks than asked pass the maximum relief, take the "
                         "rest from patches within this many times it (after every planar "
                         "one; each weighs less by its roughness). 1: none."))
        add(_number("ORTHO_SIGMA_M", "Ortho accuracy (m)", DOUBLE, 0.0, minValue=0.0,
                    advanced=True,
                    help="The ortho's horizontal accuracy (standard deviation per axis, m): each "
                         "pose's standard deviations include it."))
        add(_number("DEM_SIGMA_M", "DEM accuracy (m)", DOUBLE, 0.0, minValue=0.0, advanced=True,
                    help="The DEM's vertical accuracy (m), on top of its roughness under each "
                         "feature, which every landmark's height sigma holds anyway."))
        add(_number("SEARCH_RADIUS_M", "Search radius (m)", DOUBLE, optional=True,
                    minValue=0.01, advanced=True,
                    help="Radius (m) within which a landmark must be unambiguous; empty: 60 m, "
                         "at most 256 ortho pixels."))
        add(_number("MAX_AMBIGUITY", "Maximum ambiguity", DOUBLE, 0.7, advanced=True,
                    help="Largest second/best autocorrelation peak ratio accepted."))
        add(_help("The database's GeoJSON (OUT.chips.npz is written beside it).",
                  QgsProcessingParameterFileDestination("OUT", "Landmark database",
                                                        "GeoJSON (*.geojson)")))
        self.addOutput(QgsProcessingOutputVectorLayer("LANDMARKS", "Landmarks",
                                                      QgsProcessing.TypeVectorPoint))
        self.addOutput(QgsProcessingOutputNumber("COUNT_WRITTEN", "Landmarks written"))

    def processAlgorithm(self, parameters, context, feedback):
        ortho = self._raster_path(parameters, "ORTHO", context)
        dem = self._raster_path(parameters, "DEM", context, required=False)
        out = self.parameterAsFileOutput(parameters, "OUT", context)
        if not out.lower().endswith(".geojson"):
            out += ".geojson"
        args = ["landmarks", ortho, "--out", out, "--json",
                "--count", str(self.parameterAsInt(parameters, "COUNT", context)),
                "--chip-px", str(self.parameterAsInt(parameters, "CHIP_PX", context)),
                "--feature-px", str(self.parameterAsInt(parameters, "FEATURE_PX", context)),
                "--min-distance-px",
                str(self.parameterAsInt(parameters, "MIN_DISTANCE_PX", context)),
                "--max-ambiguity", repr(self.parameterAsDouble(parameters, "MAX_AMBIGUITY",
                                                               context)),
                "--ortho-sigma-m", repr(self.parameterAsDouble(parameters, "ORTHO_SIGMA_M",
                                                               context)),
                "--dem-sigma-m", repr(self.parameterAsDouble(parameters, "DEM_SIGMA_M", context)),
                "--relief-fill", repr(self.parameterAsDouble(parameters, "RELIEF_FILL", context))]
        if dem:
            args += ["--dem", dem]
        if parameters.get("HEIGHT") not in (None, ""):
            args += ["--height", repr(self.parameterAsDouble(parameters, "HEIGHT", context))]
        if parameters.get("DEM_NODATA") not in (None, ""):
            args += ["--dem-nodata",
                     repr(self.parameterAsDouble(parameters, "DEM_NODATA", context))]
        ortho_nodata = self.parameterAsString(parameters, "ORTHO_NODATA", context).strip()
        if ortho_nodata:
            args += ["--ortho-nodata", ortho_nodata]
        if parameters.get("SEARCH_RADIUS_M") not in (None, ""):
            args += ["--search-radius-m",
                     repr(self.parameterAsDouble(parameters, "SEARCH_RADIUS_M", context))]
        if parameters.get("FRAME_GSD_M") not in (None, ""):
            args += ["--frame-gsd-m",
                     repr(self.parameterAsDouble(parameters, "FRAME_GSD_M", context))]
        if parameters.get("MAX_RELIEF_M") not in (None, ""):
            args += ["--max-relief-m",
                     repr(self.parameterAsDouble(parameters, "MAX_RELIEF_M", context))]
        feedback.pushInfo("selecting landmarks")
        result = self._run(args, feedback)
        if result.returncode != 0:
            raise QgsProcessingException(result.error_line())
        summary = json.loads(result.stdout.strip().splitlines()[-1])
        feedback.pushInfo(f"wrote {summary['landmarks']} landmarks ({summary['crs']}) to "
                          f"{summary['database']}")
        if summary.get("note"):
            feedback.pushWarning(summary["note"])
        feedback.setProgress(100)
        database = summary["database"]
        layers.load_on_completion(context, database, "landmarks", "LANDMARKS",
                                  layers.LandmarkStyle())
        return {"OUT": database, "LANDMARKS": database, "COUNT_WRITTEN": summary["landmarks"]}


class ReportAlgorithm(AerialLdpAlgorithm):
    NAME = "report"
    DISPLAY = "HTML report of a georeferenced batch"
    SHORT_HELP = (
        "Writes one self-contained HTML page about a georeference output folder: the frame "
        "table, footprints over the orthos, residuals with their error ellipses, consensus "
        "and standard deviations, the COLMAP comparison. Runs <code>aerial-ldp report</code>.")

    def initAlgorithm(self, config=None):
        self.addParameter(_help("The output folder of aerial_ldp:georeference (its OUT).",
                                QgsProcessingParameterFile(
                                    "DIRECTORY", "Georeference output folder",
                                    behavior=QgsProcessingParameterFile.Folder)))
        output = QgsProcessingParameterFileDestination("OUTPUT", "Report", "HTML (*.html)",
                                                       optional=True, createByDefault=False)
        self.addParameter(_help("Where to write the page (default: DIRECTORY/report.html).",
                                output))
        self.addOutput(QgsProcessingOutputHtml("REPORT", "Report"))

    def processAlgorithm(self, parameters, context, feedback):
        directory = self.parameterAsFile(parameters, "DIRECTORY", context)
        args = ["report", directory]
        output = self.parameterAsFileOutput(parameters, "OUTPUT", context)
        if output:
            args += ["--output", output]
        result = self._run(args, feedback)
        if result.returncode != 0:
            raise QgsProcessingException(result.error_line())
        path = result.stdout.strip().splitlines()[-1]
        feedback.setProgress(100)
        return {"OUTPUT": path, "REPORT": path}


__all__ = ["AerialLdpAlgorithm", "LandmarksAlgorithm", "PROVIDER_ID", "ReportAlgorithm",
           "SETTING_EXE"]
