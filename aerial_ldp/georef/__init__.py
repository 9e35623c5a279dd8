"""Batch georeferencing: the product's engine, one call per frame or per batch.

:func:`georef_batch` georeferences many frames into one output directory
(resumable; in this process or on Dask) and writes the batch exports;
:func:`georef_frame` does one frame in this process. See docs/georef.md.

References
----------
Fischler & Bolles (1981), Sec. IV.A (RANSAC/LD) and IV.E.
"""

from aerial_ldp.georef.batch import BatchSummary, georef_batch, georef_frame
from aerial_ldp.georef.cluster import local_cluster
from aerial_ldp.georef.context import BatchContext, GeorefOptions
from aerial_ldp.io.result_json import FrameRecord

__all__ = ["BatchContext", "BatchSummary", "FrameRecord", "GeorefOptions", "georef_batch",
           "georef_frame", "local_cluster"]
