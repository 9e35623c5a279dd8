"""The ``georeference`` Processing algorithm: ``aerial-ldp georef`` on a batch of frames.

It builds the command line from its parameters (named as the CLI options,
upper case), runs it and declares the batch's files as Processing outputs.
Nothing here imports ``aerial_ldp``.
"""

from __future__ import annotations

import json
import os

from qgis.core import (
    QgsProcessing,
    QgsProcessingContext,
    QgsProcessingException,
    QgsProcessingOutputFile,
    QgsProcessingOutputFolder,
    QgsProcessingOutputMultipleLayers,
    QgsProcessingOutputNumber,
    QgsProcessingOutputVectorLayer,
    QgsProcessingParameterBoolean,
    QgsProcessingParameterCrs,
    QgsProcessingParameterEnum,
    QgsProcessingParameterFile,
    QgsProcessingParameterFolderDestination,
    QgsProcessingParameterMultipleLayers,
    QgsProcessingParameterRasterLayer,
    QgsProcessingParameterString,
)

from . import layers
from .algorithms import DOUBLE, INT, AerialLdpAlgorithm, _help, _number

# the choices of `aerial-ldp georef --similarity`
SIMILARITIES = ["auto", "ncc", "cfog"]
ATTITUDES = ["gimbal", "body"]
CAMERA_FILES = ("Camera files (*.json *.yaml *.yml *.xml *.txt *.jpg *.jpeg *.tif *.tiff);;"
                "All files (*)")
NAV_FILES = "Navigation (*.json *.txt *.csv);;All files (*)"


def _crs_text(crs) -> str:
    """A QGIS CRS for the CLI: its authority code, or its WKT for a user-defined one
    (``USER:100000``, which pyproj does not know)."""
    authid = crs.authid()
    return authid if authid and not authid.upper().startswith("USER:") else crs.toWkt()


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
                said = "; ".join([entry["reason"], *(entry.get("warnings") or [])])
                feedback.pushWarning(f"frame {entry['frame']} failed: {said}")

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


def _read_json(path: str):
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def _json_or_none(text: str):
    try:
        value = json.loads(text)
    except ValueError:
        return None
    return value if isinstance(value, dict) else None


__all__ = ["GeoreferenceAlgorithm"]
