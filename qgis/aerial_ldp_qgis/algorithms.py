"""The Processing algorithms: ``landmarks``, ``georeference`` and ``report``.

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
    QgsProcessingContext,
    QgsProcessingException,
    QgsProcessingOutputFile,
    QgsProcessingOutputFolder,
    QgsProcessingOutputHtml,
    QgsProcessingOutputMultipleLayers,
    QgsProcessingOutputNumber,
    QgsProcessingOutputVectorLayer,
    QgsProcessingParameterBoolean,
    QgsProcessingParameterCrs,
    QgsProcessingParameterDefinition,
    QgsProcessingParameterEnum,
    QgsProcessingParameterFile,
    QgsProcessingParameterFileDestination,
    QgsProcessingParameterFolderDestination,
    QgsProcessingParameterMultipleLayers,
    QgsProcessingParameterNumber,
    QgsProcessingParameterRasterLayer,
    QgsProcessingParameterString,
)

from . import layers, runner

PROVIDER_ID = "aerial_ldp"
# the choices of `aerial-ldp georef --similarity`
SIMILARITIES = ["auto", "ncc", "cfog"]
ATTITUDES = ["gimbal", "body"]
CAMERA_FILES = ("Camera files (*.json *.yaml *.yml *.xml *.txt *.jpg *.jpeg *.tif *.tiff);;"
                "All files (*)")
NAV_FILES = "Navigation (*.json *.txt *.csv);;All files (*)"
SETTING_EXE = "AERIAL_LDP_EXE"


def _crs_text(crs) -> str:
    """A QGIS CRS for the CLI: its authority code, or its WKT for a user-defined one
    (``USER:100000``, which pyproj does not know)."""
    authid = crs.authid()
    return authid if authid and not authid.upper().startswith("USER:") else crs.toWkt()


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
        add(_number("DEM_NODATA", "DEM nodata value", DOUBLE, optional=True, advanced=True,
                    help="The DEM value meaning 'no height', for a DEM file that tags none."))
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
        add(_number("ORTHO_SIGMA_M", "Ortho accuracy (m)", DOUBLE, 0.0, minValue=0.0,
                    advanced=True,
                    help="The ortho's horizontal accuracy (standard deviation per axis, m): each "
                         "pose's standard deviations include it."))
        add(_number("DEM_SIGMA_M", "DEM accuracy (m)", DOUBLE, 0.0, minValue=0.0, advanced=True,
                    help="The DEM's vertical accuracy (m), on top of its roughness under each "
                         "feature, which every landmark's height sigma holds anyway."))
        add(_number("SEARCH_RADIUS_M", "Search radius (m)", DOUBLE, 60.0, advanced=True,
                    help="Radius (m) within which a landmark must be unambiguous."))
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
                "--search-radius-m",
                repr(self.parameterAsDouble(parameters, "SEARCH_RADIUS_M", context)),
                "--max-ambiguity", repr(self.parameterAsDouble(parameters, "MAX_AMBIGUITY",
                                                               context)),
                "--ortho-sigma-m", repr(self.parameterAsDouble(parameters, "ORTHO_SIGMA_M",
                                                               context)),
                "--dem-sigma-m", repr(self.parameterAsDouble(parameters, "DEM_SIGMA_M", context))]
        if dem:
            args += ["--dem", dem]
        if parameters.get("HEIGHT") not in (None, ""):
            args += ["--height", repr(self.parameterAsDouble(parameters, "HEIGHT", context))]
        if parameters.get("DEM_NODATA") not in (None, ""):
            args += ["--dem-nodata",
                     repr(self.parameterAsDouble(parameters, "DEM_NODATA", context))]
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


class GeoreferenceAlgorithm(AerialLdpAlgorithm):
    NAME = "georeference"
    DISPLAY = "Georeference frames (RANSAC/LD)"
    SHORT_HELP = (
        "Georeferences aerial frames against a landmark database: cross correlation of the "
        "landmark chips in each frame, RANSAC location determination (Fischler &amp; Bolles "
        "1981, Sec. IV.A), then per frame a result JSON (pose with standard deviations), the "
        "footprint, the frame with its GCPs and an orthorectified GeoTIFF; per batch a "
        "manifest, Metashape OPK, ODM gcp_list.txt and a COLMAP model. Resumable: a rerun into "
        "the same OUT skips finished frames. A frame that fails is reported as a warning "
        "with its reason; the algorithm fails only if the batch cannot run or no frame is "
        "georeferenced. Runs <code>aerial-ldp georef</code>.")

    def initAlgorithm(self, config=None):
        add = self.addParameter
        add(_help("Frame images (TIFF, PNG, JPEG); a frame's name is its file stem, as in the "
                  "NAV file.", QgsProcessingParameterMultipleLayers("FRAMES", "Frames",
                                                                     QgsProcessing.TypeFile)))
        add(_help("Landmark database GeoJSON (NAME.chips.npz beside it), e.g. the output of "
                  "aerial_ldp:landmarks.",
                  QgsProcessingParameterFile("LANDMARKS", "Landmark database",
                                             extension="geojson")))
        add(_help("Camera file: camera.json, OpenCV calibration (JSON, YAML, XML), COLMAP "
                  "cameras.txt, OpenSfM / ODM cameras.json or reconstruction.json, Orthority "
                  "interior parameters (YAML), or a frame (a DJI frame's factory calibration "
                  "from its XMP, else an approximate camera from its EXIF).",
                  QgsProcessingParameterFile("CAMERA", "Camera", fileFilter=CAMERA_FILES)))
        add(_help("How well the camera is known (1 sigma), e.g. 'focal=0.5%,pp=6.8' or "
                  "'focal=3%,pp=27,k1=0.1,k2=0.1,p=0.002' (a term not named is exact; "
                  "'exact': all). Empty: exact for a calibration; DJI's factory calibration "
                  "and an approximate EXIF camera get their defaults.",
                  QgsProcessingParameterString("CAMERA_SIGMA", "Camera uncertainty",
                                               optional=True), advanced=True))
        add(_help("Navigation prior of every frame: nav.json, ODM geo.txt, or a CSV with a "
                  "header (Orthority's: filename, x y z or latitude longitude altitude, omega "
                  "phi kappa or roll pitch yaw). Not set: the frames' own EXIF GPS and XMP "
                  "attitude (a DJI frame: give HEIGHT_REFERENCE and NAV_SIGMA_DEG).",
                  QgsProcessingParameterFile("NAV", "Navigation", fileFilter=NAV_FILES,
                                             optional=True)))
        add(_help("CRS of a navigation CSV's x, y, z when no .prj lies beside it.",
                  QgsProcessingParameterCrs("NAV_CRS", "Navigation CSV CRS", optional=True),
                  advanced=True))
        add(_help("How navigation heights are read: 'ellipsoidal' or a vertical CRS (e.g. "
                  "EPSG:5773, EGM96). Required for EXIF altitudes above sea level.",
                  QgsProcessingParameterString("HEIGHT_REFERENCE", "Height reference",
                                               optional=True)))
        add(_help("EXIF/XMP navigation: the gimbal's (camera's) or the airframe's attitude.",
                  QgsProcessingParameterEnum("ATTITUDE", "Attitude", ATTITUDES,
                                             defaultValue="gimbal", usesStaticStrings=True),
                  advanced=True))
        add(_number("NAV_SIGMA_M", "Prior position accuracy (m)", DOUBLE, optional=True,
                    minValue=0.0, advanced=True,
                    help="Prior position accuracy (m) where the navigation gives none."))
        add(_number("NAV_SIGMA_DEG", "Prior attitude accuracy (deg)", DOUBLE, optional=True,
                    minValue=0.0,
                    help="Prior attitude accuracy (deg) where the navigation gives none "
                         "(DJI's EXIF gives none)."))
        add(_number("NAV_SIGMA_MIN_M", "Least prior position accuracy (m)", DOUBLE, 1.0,
                    minValue=0.0, advanced=True,
                    help="A smaller stated position accuracy (an RTK receiver's 1-2 cm, which "
                         "leaves out lever arm, trigger latency and the reference's own "
                         "error) is raised to this, and the frame's result says so."))
        add(_help("DEM GeoTIFF for footprints and orthos (default: the one the database "
                  "records, if it exists).",
                  QgsProcessingParameterRasterLayer("DEM", "DEM", optional=True)))
        add(_number("WORKERS", "Workers", INT, 1, minValue=1,
                    help="Dask LocalCluster worker processes (1 = in the command's process)."))
        add(_help("Address of a running Dask scheduler (instead of WORKERS), e.g. "
                  "tcp://10.0.0.5:8786.",
                  QgsProcessingParameterString("SCHEDULER", "Dask scheduler", optional=True),
                  advanced=True))
        add(_help("Also run pycolmap's resection on the same matches and tabulate the "
                  "differences.",
                  QgsProcessingParameterBoolean("COMPARE_COLMAP", "Compare with COLMAP", False)))
        add(_help("truth.json for the comparison (default: beside NAV, if present).",
                  QgsProcessingParameterFile("TRUTH", "Truth", extension="json", optional=True),
                  advanced=True))
        add(_help("Output CRS if the NAV file fixes none (default: the landmarks').",
                  QgsProcessingParameterCrs("CRS", "Output CRS", optional=True), advanced=True))
        add(_number("ORTHO_GSD", "Ortho cell size (m)", DOUBLE, optional=True, minValue=1e-6,
                    advanced=True, help="Ortho cell size in metres (default: the frame's GSD)."))
        add(_help("Skip the orthorectified GeoTIFFs.",
                  QgsProcessingParameterBoolean("NO_ORTHO", "No orthos", False), advanced=True))
        add(_help("Matcher settings: a JSON object whose keys are the matcher's options "
                  "(MatchOptions fields), e.g. {\"similarity\": \"cfog\", \"max_peaks\": 3}. "
                  "An unknown key or a bad value is an error. SIMILARITY overrides it.",
                  QgsProcessingParameterFile("MATCH_CONFIG", "Matcher config", extension="json",
                                             optional=True), advanced=True))
        add(_help("Similarity of the correlator: ncc (the paper's NCC), cfog (gradient "
                  "orientations, for a reference of another date or sensor), auto (NCC, then "
                  "CFOG on a frame NCC mostly misses). Not set: MATCH_CONFIG's, else auto.",
                  QgsProcessingParameterEnum("SIMILARITY", "Similarity", SIMILARITIES,
                                             defaultValue=None, optional=True,
                                             usesStaticStrings=True), advanced=True))
        add(_number("SEED", "Seed", INT, 0, advanced=True,
                    help="RANSAC/LD seed (results are reproducible)."))
        add(_help("Output directory (created; a rerun resumes it).",
                  QgsProcessingParameterFolderDestination("OUT", "Output folder")))
        self.addOutput(QgsProcessingOutputVectorLayer("FOOTPRINTS", "Footprints",
                                                      QgsProcessing.TypeVectorPolygon))
        self.addOutput(QgsProcessingOutputMultipleLayers("ORTHO_LAYERS", "Orthorectified frames"))
        self.addOutput(QgsProcessingOutputFolder("ORTHOS", "Per-frame outputs folder"))
        self.addOutput(QgsProcessingOutputFile("MANIFEST", "Manifest"))
        self.addOutput(QgsProcessingOutputFile("OPK", "Metashape OPK text"))
        self.addOutput(QgsProcessingOutputFile("GCP_LIST", "ODM gcp_list.txt"))
        self.addOutput(QgsProcessingOutputFolder("COLMAP", "COLMAP text model"))
        self.addOutput(QgsProcessingOutputNumber("DONE", "Frames georeferenced"))
        self.addOutput(QgsProcessingOutputNumber("FAILED", "Frames failed"))
        self.addOutput(QgsProcessingOutputNumber("SKIPPED", "Frames done by an earlier run"))

    def _crs_option(self, parameters, name: str, option: str, context) -> list[str]:
        """``[option, CRS]`` for a set CRS parameter, ``[]`` for an unset one."""
        crs = self.parameterAsCrs(parameters, name, context)
        return [option, _crs_text(crs)] if crs.isValid() else []

    def _args(self, parameters, context) -> tuple[list[str], str]:
        frames = self.parameterAsFileList(parameters, "FRAMES", context)
        if not frames:
            raise QgsProcessingException("FRAMES: no frame given")
        out = self.parameterAsString(parameters, "OUT", context)
        args = ["georef", *frames,
                "--landmarks", self.parameterAsFile(parameters, "LANDMARKS", context),
                "--camera", self.parameterAsFile(parameters, "CAMERA", context),
                "--out", out,
                "--seed", str(self.parameterAsInt(parameters, "SEED", context)),
                "--progress", "json", "--json"]
        nav = self._file(parameters, "NAV", context)
        if nav:
            args += ["--nav", nav]
        args += self._crs_option(parameters, "NAV_CRS", "--nav-crs", context)
        camera_sigma = self.parameterAsString(parameters, "CAMERA_SIGMA", context).strip()
        if camera_sigma:  # checked by the CLI, whose one-line error the algorithm shows
            args += ["--camera-sigma", camera_sigma]
        height_reference = self.parameterAsString(parameters, "HEIGHT_REFERENCE", context)
        if height_reference:
            args += ["--height-reference", height_reference]
        args += ["--attitude", self.parameterAsEnumString(parameters, "ATTITUDE", context)
                 or "gimbal"]
        for name, option in (("NAV_SIGMA_M", "--nav-sigma-m"), ("NAV_SIGMA_DEG", "--nav-sigma-deg"),
                             ("NAV_SIGMA_MIN_M", "--nav-sigma-min-m")):
            if parameters.get(name) not in (None, ""):
                args += [option, repr(self.parameterAsDouble(parameters, name, context))]
        dem = self._raster_path(parameters, "DEM", context, required=False)
        if dem:
            args += ["--dem", dem]
        scheduler = self.parameterAsString(parameters, "SCHEDULER", context)
        if scheduler:
            args += ["--scheduler", scheduler]
        else:
            args += ["--workers", str(self.parameterAsInt(parameters, "WORKERS", context))]
        if self.parameterAsBoolean(parameters, "COMPARE_COLMAP", context):
            args.append("--compare-colmap")
        truth = self._file(parameters, "TRUTH", context)
        if truth:
            args += ["--truth", truth]
        args += self._crs_option(parameters, "CRS", "--crs", context)
        if parameters.get("ORTHO_GSD") not in (None, ""):
            args += ["--ortho-gsd", repr(self.parameterAsDouble(parameters, "ORTHO_GSD", context))]
        if self.parameterAsBoolean(parameters, "NO_ORTHO", context):
            args.append("--no-ortho")
        match_config = self._file(parameters, "MATCH_CONFIG", context)
        if match_config:
            args += ["--match-config", match_config]
        similarity = self.parameterAsEnumString(parameters, "SIMILARITY", context)
        if similarity:
            args += ["--similarity", similarity]
        return args, out

    def processAlgorithm(self, parameters, context, feedback):
        args, out = self._args(parameters, context)
        manifest_path = os.path.join(out, "manifest.json")
        warned: set[str] = set()

        def warn(entry):
            if entry["frame"] not in warned:
                warned.add(entry["frame"])
                feedback.pushWarning(f"frame {entry['frame']} failed: {entry['reason']}")

        def on_item(event):
            # the manifest holds the reason; it is rewritten before each event
            if event.get("status") == "failed":
                for entry in _read_json(manifest_path)["frames"]:
                    if entry["frame"] == event.get("item") and entry["status"] == "failed":
                        warn(entry)

        result = self._run(args, feedback, on_item=on_item)
        summary = _json_or_none(result.stdout)
        if summary is None or not os.path.isfile(manifest_path):
            # the batch could not start: the command's own one-line error
            raise QgsProcessingException(result.error_line())
        manifest = _read_json(manifest_path)
        entries = manifest["frames"]
        done = ("done", "done_with_warnings")  # the latter: solved, some output not made
        failed = [e for e in entries if e["status"] not in done]
        for e in failed:
            warn(e)
        for e in entries:
            if e["status"] == "done_with_warnings":
                feedback.pushWarning(f"frame {e['frame']}: {'; '.join(e.get('warnings', []))}")
        if summary["done"] == 0:
            first = f" (first: {failed[0]['frame']}: {failed[0]['reason']})" if failed else ""
            raise QgsProcessingException(f"no frame was georeferenced: {len(failed)} of "
                                         f"{len(entries)} failed{first}")
        feedback.pushInfo(f"{summary['done']} of {len(entries)} frames georeferenced "
                          f"({summary['skipped']} by an earlier run), {summary['failed']} failed")
        batch = manifest.get("batch_outputs", {})
        orthos = [os.path.join(out, e["outputs"]["ortho"]) for e in entries
                  if e["status"] in done and "ortho" in e["outputs"]]

        def batch_file(key):
            return os.path.join(out, batch[key]) if key in batch else None

        footprints = batch_file("footprints")
        if footprints is None:
            feedback.pushWarning("no footprints or orthos were written: the batch had no DEM "
                                 "(give DEM, or a database that records one)")
        self._load(context, footprints, orthos)
        return {"OUT": out, "FOOTPRINTS": footprints, "ORTHO_LAYERS": orthos,
                "ORTHOS": os.path.join(out, "frames"), "MANIFEST": manifest_path,
                "OPK": batch_file("opk"), "GCP_LIST": batch_file("odm_gcp_list"),
                "COLMAP": batch_file("colmap"), "DONE": summary["done"],
                "FAILED": summary["failed"], "SKIPPED": summary["skipped"]}

    def _load(self, context: QgsProcessingContext, footprints, orthos) -> None:
        """In the desktop: orthos in a group, the styled footprints above them."""
        for path in orthos:
            layers.load_on_completion(context, path, os.path.basename(path)[:-len(".ortho.tif")],
                                      "ORTHO_LAYERS", layers.OrthoGroup())
        if footprints:
            layers.load_on_completion(context, footprints, "footprints", "FOOTPRINTS",
                                      layers.FootprintStyle())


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


def _read_json(path: str):
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def _json_or_none(text: str):
    try:
        value = json.loads(text)
    except ValueError:
        return None
    return value if isinstance(value, dict) else None


ALGORITHMS = (LandmarksAlgorithm, GeoreferenceAlgorithm, ReportAlgorithm)

__all__ = ["ALGORITHMS", "PROVIDER_ID", "SETTING_EXE"]
