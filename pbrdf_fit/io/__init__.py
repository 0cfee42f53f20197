"""Input and output: goniometer tables, DHR spectra, refractive indices, material files."""

from .column_map import ColumnMap, load_column_map
from .dhr_spectra import DHR_FORMATS, DHRSpectrum, load_dhr_spectrum
from .goniometer import element_columns, table_geometry, write_goniometer
from .goniometer_formats import GONIOMETER_FORMATS, detect_format, load_goniometer
from .refractive_index import DEFAULT_PAGES, RefractiveIndex, list_materials, refractive_index
from ._text import POLICIES as ON_INVALID
from .run_data import load_run_data

#: the material file formats ``export`` writes (io/material_dirsig.py, io/material_mitsuba.py)
EXPORT_FORMATS = ("dirsig", "mitsuba")

__all__ = ["ColumnMap", "load_column_map", "element_columns", "table_geometry", "write_goniometer",
           "GONIOMETER_FORMATS", "detect_format", "load_goniometer", "DHR_FORMATS", "DHRSpectrum",
           "load_dhr_spectrum", "DEFAULT_PAGES", "RefractiveIndex", "list_materials",
           "refractive_index", "load_run_data", "ON_INVALID", "EXPORT_FORMATS"]
