"""Column maps: how the columns of a goniometer file map onto the canonical table.

A :class:`ColumnMap` is the complete description of a delimited text file — which file column holds
which quantity, the units, the azimuth convention and which side is specular. The built-in formats
(:mod:`pbrdf_fit.io.goniometer_formats`) are column maps; the ``"columns"`` format takes one from the
user (a mapping or a YAML file) so that any lab's text export can be read without code.

YAML form (every key but ``columns`` is optional; defaults shown)::

    columns:            # canonical name: file column name
      theta_i: zenith_in
      phi_i: azimuth_in
      theta_r: zenith_out
      phi_r: azimuth_out
      f00: brdf
      # optional: wavelength, phi (relative azimuth, instead of phi_i/phi_r), f00_sigma,
      #           m01 ... m33 and m01_sigma ... (0-based Mueller indices, m01 = F01/F00)
    delimiter: whitespace     # or "," ";" "\\t"
    comment: "#"
    header: line              # line | comment (names on the last comment line before the data)
                              # | none (give names:)
    names: []                 # column names when header: none
    angle_unit: deg           # deg | rad
    wavelength_unit: um       # um | nm
    wavelength: null          # a constant wavelength (in wavelength_unit) when there is no column
    azimuth: source           # phi_i is the azimuth of the direction toward the source (source)
                              # or of the incident propagation vector (propagation)
    relative_azimuth: forward # a 'phi' column: 0 = specular side (forward, DESIGN §3) or
                              # 0 = backscatter (backward: Priest-Germer / Hyde phi' = phi - 180)
    specular_side: positive   # in-plane data without azimuths: sign of theta_r on the specular side
    signed_zenith: false      # negative zenith = same zenith at azimuth + 180 (NIST, Scatterworks)
    mueller: normalized       # element columns hold F_ij/F_00 (normalized) or F_ij in 1/sr (absolute)
    f00_rel_sigma: 0.02       # relative F00 uncertainty assumed when there is no f00_sigma column
    m_sigma: 0.02             # absolute element uncertainty assumed when there is no m_ij_sigma column

Units are checked against the numbers (:mod:`pbrdf_fit.io._units`): a wavelength that is outside
0.1–100 µm in ``wavelength_unit`` is an error that says which unit it looks like; zeniths in
``deg`` that all fit in π/2 warn (``radians?``); ``rad`` angles above 2π are an error. A malformed
map (``columns: null``, a numeric column name: quote it, ``'1'``) is a ConfigError.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np
import yaml

from ..errors import ConfigError
from ._text import quote

__all__ = ["ColumnMap", "ELEMENTS", "QUANTITIES", "load_column_map"]

ELEMENTS = tuple(f"m{i}{j}" for i in range(4) for j in range(4) if (i, j) != (0, 0))
QUANTITIES = ("wavelength", "theta_i", "phi_i", "theta_r", "phi_r", "phi", "f00", "f00_sigma",
              *ELEMENTS, *(f"{e}_sigma" for e in ELEMENTS))
REQUIRED = ("theta_i", "theta_r", "f00")
DELIMITERS = {"whitespace": None, ",": ",", ";": ";", "\t": "\t", "tab": "\t"}
CHOICES = {
    "header": ("line", "comment", "none"),
    "angle_unit": ("deg", "rad"),
    "wavelength_unit": ("um", "nm"),
    "azimuth": ("source", "propagation"),
    "relative_azimuth": ("forward", "backward"),
    "specular_side": ("positive", "negative"),
    "mueller": ("normalized", "absolute"),
}


@dataclass(frozen=True)
class ColumnMap:
    """Description of a delimited goniometer text file (see the module docstring for each key)."""

    columns: dict = field(default_factory=dict)
    delimiter: str | None = None
    comment: str = "#"
    header: str = "line"
    names: tuple = ()
    angle_unit: str = "deg"
    wavelength_unit: str = "um"
    wavelength: float | None = None
    azimuth: str = "source"
    relative_azimuth: str = "forward"
    specular_side: str = "positive"
    signed_zenith: bool = False
    mueller: str = "normalized"
    f00_rel_sigma: float = 0.02
    m_sigma: float = 0.02

    def __post_init__(self):
        where = "column map"
        for key, allowed in CHOICES.items():
            if not isinstance(getattr(self, key), str) or getattr(self, key) not in allowed:
                raise ConfigError(f"{where}: {key} = {quote(getattr(self, key))} is not allowed; "
                                  f"valid: {allowed}")
        if not isinstance(self.columns, dict):
            raise ConfigError(f"{where}: columns = {quote(self.columns)} must be a mapping of "
                              f"quantity -> file column name, e.g. {{theta_i: zenith_in, theta_r: "
                              f"zenith_out, f00: brdf}}")
        cols = dict(self.columns)
        for q in cols:
            if not isinstance(q, str) or q not in QUANTITIES:
                close = difflib.get_close_matches(str(q), QUANTITIES, n=1)
                hint = f" Did you mean {close[0]!r}?" if close else ""
                raise ConfigError(f"{where}: columns has unknown quantity {quote(q)}; valid: "
                                  f"{', '.join(QUANTITIES[:8])}, m01..m33, m01_sigma..m33_sigma.{hint}")
            if not isinstance(cols[q], str) or not cols[q]:
                raise ConfigError(f"{where}: columns.{q} = {quote(cols[q])} must be a file column "
                                  f"name (a non-empty string; quote a numeric name in YAML: '1')")
        if self.delimiter is not None and self.delimiter not in DELIMITERS.values():
            raise ConfigError(f"{where}: delimiter = {quote(self.delimiter)} is not allowed; valid: "
                              f"{list(DELIMITERS)}")
        if self.comment is not None and not (isinstance(self.comment, str) and self.comment
                                             and not self.comment.isspace()):
            raise ConfigError(f"{where}: comment = {quote(self.comment)} must be a non-blank string "
                              f"(the prefix of comment lines) or null")
        if not isinstance(self.names, (list, tuple)) or not all(
                isinstance(x, str) and x for x in self.names):
            raise ConfigError(f"{where}: names = {quote(self.names)} must be a list of column names "
                              f"(non-empty strings)")
        if not isinstance(self.signed_zenith, bool):
            raise ConfigError(f"{where}: signed_zenith = {quote(self.signed_zenith)} must be true or "
                              f"false")
        missing = [q for q in REQUIRED if q not in cols]
        if missing:
            raise ConfigError(f"{where}: columns lacks the required quantities {missing}")
        if "phi" in cols and ("phi_i" in cols or "phi_r" in cols):
            raise ConfigError(f"{where}: give either a relative azimuth 'phi' or both 'phi_i' and "
                              "'phi_r', not both")
        if ("phi_i" in cols) != ("phi_r" in cols):
            raise ConfigError(f"{where}: 'phi_i' and 'phi_r' come as a pair (got only "
                              f"{'phi_i' if 'phi_i' in cols else 'phi_r'})")
        if ("wavelength" in cols) == (self.wavelength is not None):
            raise ConfigError(f"{where}: give exactly one of a 'wavelength' column and a constant "
                              f"wavelength (got column={cols.get('wavelength')!r}, "
                              f"constant={self.wavelength!r})")
        if self.wavelength is not None and not (isinstance(self.wavelength, (int, float))
                                                and not isinstance(self.wavelength, bool)
                                                and np.isfinite(self.wavelength)
                                                and self.wavelength > 0):
            raise ConfigError(f"{where}: wavelength = {quote(self.wavelength)} must be a positive "
                              f"number (in wavelength_unit)")
        if self.header == "none" and not self.names:
            raise ConfigError(f"{where}: header: none needs the column names in 'names'")
        for key in ("f00_rel_sigma", "m_sigma"):
            v = getattr(self, key)
            if not (isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v)
                    and v > 0):
                raise ConfigError(f"{where}: {key} = {quote(v)} must be a positive number")
        object.__setattr__(self, "columns", cols)
        object.__setattr__(self, "names", tuple(self.names))

    @classmethod
    def from_mapping(cls, mapping, where="column map") -> ColumnMap:
        """Build from a plain mapping (as read from YAML); unknown keys are errors."""
        if not isinstance(mapping, dict):
            raise ConfigError(f"{where} must be a mapping, got {type(mapping).__name__}")
        known = {f.name for f in fields(cls)}
        unknown = sorted((k for k in mapping if k not in known), key=str)
        if unknown:
            close = difflib.get_close_matches(str(unknown[0]), sorted(known), n=1)
            hint = f" Did you mean {close[0]!r}?" if close else ""
            raise ConfigError(f"{where}: unknown key(s) {quote(unknown)}; valid keys: "
                              f"{sorted(known)}.{hint}")
        kw = dict(mapping)
        if "delimiter" in kw:
            if not isinstance(kw["delimiter"], str) or kw["delimiter"] not in DELIMITERS:
                raise ConfigError(f"{where}: delimiter = {quote(kw['delimiter'])} is not allowed; "
                                  f"valid: {list(DELIMITERS)}")
            kw["delimiter"] = DELIMITERS[kw["delimiter"]]
        return cls(**kw)


def load_column_map(source) -> ColumnMap:
    """A :class:`ColumnMap` from a mapping, a YAML file path, or a ColumnMap (returned as is)."""
    if isinstance(source, ColumnMap):
        return source
    if isinstance(source, dict):
        return ColumnMap.from_mapping(source)
    if isinstance(source, (str, Path)):
        path = Path(source)
        try:
            if not path.is_file():
                raise ConfigError(f"column map file {str(path)!r} does not exist")
            data = yaml.safe_load(path.read_text(encoding="utf-8"))
        except OSError as e:
            raise ConfigError(f"column map file {str(path)!r} could not be read: "
                              f"{e.strerror or e}") from e
        except (yaml.YAMLError, UnicodeDecodeError) as e:
            raise ConfigError(f"column map file {str(path)!r} is not valid YAML: {e}") from e
        return ColumnMap.from_mapping(data, where=f"column map {str(path)!r}")
    raise ConfigError(f"column_map must be a mapping, a YAML path or a ColumnMap, got "
                      f"{type(source).__name__}")
