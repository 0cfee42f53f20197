"""The measured data of a run file's ``data:`` section: goniometer tables and the sphere spectrum.

Shared by the main job (:func:`pbrdf_fit.run`) and by everything that rereads a finished run
(the report, re-export), so both read the inputs the same way.
"""

from __future__ import annotations

from .dhr_spectra import load_dhr_spectrum
from .goniometer_formats import load_goniometer

__all__ = ["DHR_LOADER_KEYS", "load_run_data"]

# the keys of ``data.dhr`` that describe the file (load_dhr_spectrum's keywords); the section's
# other keys (``path`` aside) are fit options, e.g. ``t1_reference``
DHR_LOADER_KEYS = ("format", "wavelength_unit", "value_unit", "theta_i_deg", "specular_included")


def load_run_data(data):
    """(list of goniometer tables, DHRSpectrum or None) of a resolved ``data:`` mapping."""
    tables = [load_goniometer(p, format=data["format"], column_map=data["column_map"],
                              on_invalid=data["on_invalid"]) for p in data["goniometer"]]
    sd = None
    if data["dhr"].get("path"):
        kw = {k: data["dhr"][k] for k in DHR_LOADER_KEYS if data["dhr"].get(k) is not None}
        sd = load_dhr_spectrum(data["dhr"]["path"], on_invalid=data["on_invalid"], **kw)
    return tables, sd
