"""What every frame job gets: the options of a georeferencing run and the batch context.

Both are picklable (files by path) so the client reads the inputs once and
hands them to every Dask worker by value.

References
----------
Fischler & Bolles (1981), Sec. IV.A (RANSAC/LD) and IV.E.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from aerial_ldp.camera import Camera
from aerial_ldp.errors import InputError

__all__ = ["GeorefOptions", "BatchContext"]


@dataclass(frozen=True)
class GeorefOptions:
    """How each frame is georeferenced and which outputs are written.

    Parameters
    ----------
    seed : int
        RANSAC/LD seed; each frame draws from ``[seed, crc32(frame name)]``,
        so a frame's result does not depend on the batch it runs in.
    crs : CRS-like, optional
        Output CRS when the nav file fixes no local frame (default: the
        landmark database's CRS, which must then be projected).
    ortho_gsd : float, optional
        Ortho cell size in metres (default: the frame's mean ground sampling
        distance).
    write_ortho : bool
        Write the orthorectified GeoTIFF (needs a DEM).
    write_gcps_tiff : bool
        Write the frame as a GeoTIFF with the consensus matches as GCPs.
    compare_colmap : bool
        Batch only: also run pycolmap's resection on the same matches
        (``compare_colmap.json`` / ``.txt``).
    locate_options : dict
        Keyword overrides for :func:`aerial_ldp.locate`.
    match_options : dict
        Fields of :class:`aerial_ldp.frontend.MatchOptions`.
    matcher : str
        ``"module:function"`` with the signature of
        :func:`aerial_ldp.frontend.match.match_frame` (tests swap in a fake).
    height_reference : str, optional
        ``"ellipsoidal"`` or a vertical CRS (``"EPSG:5773"``): how the
        navigation heights are to be read (required for EXIF altitudes above
        sea level; :func:`aerial_ldp.io.navigation.read_nav`).
    attitude : {"gimbal", "body"}
        EXIF / XMP navigation: the gimbal's (the camera's) or the airframe's
        attitude.
    nav_crs : CRS-like, optional
        The CRS of a navigation CSV's positions when no ``.prj`` lies beside
        it (:func:`aerial_ldp.io.navigation.read_nav_csv`); an error with a
        source that states its own CRS.
    nav_sigma_m, nav_sigma_deg : float, optional
        Prior position (m) and attitude (deg) accuracies for the frames whose
        navigation gives none (EXIF, a geo.txt without accuracies); a frame
        with neither is an error.
    camera_sigma : dict or None
        How well the camera is known: the fields of
        :class:`aerial_ldp.camera.IntrinsicsPrior` (``focal_rel``,
        ``principal_point_px``, ``k1``, ``k2``, ``tangential``); each pass and the
        final pose are adjusted with them
        and its covariance carries them (docs/georef.md, "The camera's own
        uncertainty"). None: by the camera file (a calibration of the
        flight: exact; DJI's factory calibration and an approximate EXIF
        camera: :func:`aerial_ldp.io.camera_file.camera_sigma_of`); ``{}``:
        exact.
    nav_sigma_min_m : float or None
        Position accuracy (m) the prior is given at least: a smaller stated
        sigma is raised to it (the frame's result says so). A navigation
        states its receiver's accuracy; an RTK fix's 1-2 cm leaves out the
        camera's lever arm and trigger latency and the reference map's own
        error: the real DJI frames of the project's benchmarks lie 2.0-2.5 m
        from their poses against RtkStd of 1 cm, and at that sigma every pose
        was outside the prior's 99.9 % region, so the narrow passes never ran
        (docs/benchmarks.md, "Front end on real imagery"). None: as stated.
    dem_nodata : float, optional
        The DEM value meaning "no height", for a DEM file that tags none
        (the file's own nodata is always honoured).
    compress : {"zstd", "deflate", "lzw", "none"}
        GeoTIFF compression of the frame and ortho GeoTIFFs (ZSTD level 1:
        3-6 x faster to write than deflate for 8-25 % more bytes, docs/georef.md).
    cog : bool
        Write the ortho as a Cloud-Optimized GeoTIFF (512 px tiles, overviews).
    gdal_threads : int
        GDAL's threads compressing the GeoTIFFs (``NUM_THREADS``); the default
        1 keeps a worker on its one core, 2 moves compression onto a second.
    fsync : bool
        Fsync every file written (:func:`aerial_ldp.io.atomic.durable_writes`),
        so a finished frame survives a crash of the machine, not only of the
        batch. Off by default: a kill loses nothing without it, and a rerun
        redoes a frame whose files a machine crash left short (their sizes
        are in its result). It costs a batch of 500 px frames 8-20 % more
        time in one process (docs/georef.md, "Resume and kill safety").
    """

    seed: int = 0
    crs: object = None
    ortho_gsd: float | None = None
    write_ortho: bool = True
    write_gcps_tiff: bool = True
    compare_colmap: bool = False
    locate_options: dict = field(default_factory=dict)
    match_options: dict = field(default_factory=dict)
    matcher: str = "aerial_ldp.frontend.match:match_frame"
    height_reference: str | None = None
    attitude: str = "gimbal"
    nav_crs: str | None = None
    nav_sigma_m: float | None = None
    nav_sigma_deg: float | None = None
    nav_sigma_min_m: float | None = 1.0
    camera_sigma: dict | None = None
    dem_nodata: float | None = None
    compress: str = "zstd"
    cog: bool = True
    gdal_threads: int = 1
    fsync: bool = False

    def __post_init__(self) -> None:
        from aerial_ldp.io.geotiff import COMPRESSIONS

        if self.compress not in COMPRESSIONS:
            raise InputError(f"`compress` must be one of {', '.join(COMPRESSIONS)}, "
                             f"got {self.compress!r}")
        if self.nav_sigma_min_m is not None and not self.nav_sigma_min_m >= 0:
            raise InputError(f"`nav_sigma_min_m` must be >= 0 or None, got {self.nav_sigma_min_m!r}")
        if self.camera_sigma is not None:
            from aerial_ldp.camera import IntrinsicsPrior

            try:
                IntrinsicsPrior(**self.camera_sigma)
            except TypeError as error:
                raise InputError(f"`camera_sigma`: {error}") from None
        if not (isinstance(self.gdal_threads, int) and self.gdal_threads >= 1):
            raise InputError(f"`gdal_threads` must be a positive integer, got {self.gdal_threads!r}")


@dataclass(frozen=True)
class BatchContext:
    """Everything a worker needs for one frame (picklable; files by path).

    Parameters
    ----------
    landmarks : str
        Landmark database path (``NAME.geojson`` + ``NAME.chips.npz``).
    camera : Camera
    nav : dict
        Navigation entries by frame name (``NavPrior.from_nav`` keys).
    local_frame : dict
        ``LocalFrame.as_dict()`` of the solving frame; its CRS is the output CRS.
    out_dir : str
    dem : str or None
        DEM GeoTIFF for the footprint and the ortho (in any CRS; reprojected
        to the output CRS by rasterio if needed). None: no footprint/ortho.
    options : GeorefOptions
    fingerprints : dict
        ``{frame name: fingerprint}`` of what each frame is made from now
        (:mod:`aerial_ldp.georef.fingerprint`); stored in its result.
    camera_caveat : str
        What the frames' results must say of the camera (an approximate EXIF
        camera, DJI's factory calibration; ``""`` for a calibration):
        :func:`aerial_ldp.io.camera_file.camera_caveat`.
    camera_sigma : dict
        The camera's uncertainty the frames are adjusted with
        (:class:`aerial_ldp.camera.IntrinsicsPrior` fields; ``{}``: exact):
        ``GeorefOptions.camera_sigma`` or the camera file's.
    height_reference : str
        The reference of the landmarks' heights, and so of the poses' and
        the DEM's as the frames use them: ``"ellipsoidal"`` or a vertical CRS
        (:func:`aerial_ldp.georef.job.database_heights`).
    force_since_ns : int, optional
        ``--force``: a result written before this time (``time_ns``) is not
        reused, even with the same fingerprint.
    """

    landmarks: str
    camera: Camera
    nav: dict
    local_frame: dict
    out_dir: str
    dem: str | None = None
    options: GeorefOptions = field(default_factory=GeorefOptions)
    fingerprints: dict = field(default_factory=dict)
    force_since_ns: int | None = None
    camera_caveat: str = ""
    camera_sigma: dict = field(default_factory=dict)
    height_reference: str = "ellipsoidal"
