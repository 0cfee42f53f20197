"""Parameter specifications of model terms: name, unit, allowed domain, meaning.

A :class:`ParamSpec` is declared once per parameter and drives validation at the Python boundary
(here) and, in later layers, optimizer bounds, sampler transforms and report tables.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .errors import ModelError

__all__ = ["ParamSpec", "check_value", "DISPLAY_LABELS", "display_label"]


#: how each documented parameter is written in figures and tables (symbol, unit)
DISPLAY_LABELS = {
    "n": ("n", ""), "k": ("k", ""), "n_b": ("n_b", ""),
    "sigma": ("σ", "slope"), "alpha": ("α", ""), "g": ("g", ""),
    "rho_s": ("ρ_s", ""), "bias": ("BIAS", ""), "rho_L": ("ρ_L", ""),
    "rho_V": ("ρ_V", "sr⁻¹"), "rho_B": ("ρ_B", ""), "tau": ("τ", "rad"), "omega": ("Ω", "rad"),
}


def display_label(label: str) -> str:
    """``"sigma@0.6328"`` → ``"σ (0.6328 µm)"``; ``"rho_V"`` → ``"ρ_V [sr⁻¹]"``; unknown names
    are returned as they are."""
    name, _, wl = label.partition("@")
    symbol, unit = DISPLAY_LABELS.get(name, (name, ""))
    out = symbol + (f" [{unit}]" if unit and unit != "slope" else "")
    return out + (f" ({wl} µm)" if wl else "")


@dataclass(frozen=True)
class ParamSpec:
    """Declaration of one model parameter.

    ``lower``/``upper`` bound the physical domain; ``*_open`` marks an excluded end point.
    """

    name: str
    unit: str
    lower: float = -math.inf
    upper: float = math.inf
    lower_open: bool = False
    upper_open: bool = False
    doc: str = ""

    def domain_text(self) -> str:
        lo = "(" if self.lower_open else "["
        hi = ")" if self.upper_open else "]"
        return f"{lo}{self.lower:g}, {self.upper:g}{hi}"

    def check(self, value, where: str = "") -> None:
        check_value(self.name, value, self.lower, self.upper, self.lower_open, self.upper_open, where,
                    self.unit)


def check_value(name, value, lower, upper, lower_open=False, upper_open=False, where="", unit="",
                kind="parameter"):
    """Raise :class:`ModelError` if any element of ``value`` is non-finite or outside the domain."""
    arr = np.asarray(value, dtype=float)
    bad = ~np.isfinite(arr)
    bad |= (arr <= lower) if lower_open else (arr < lower)
    bad |= (arr >= upper) if upper_open else (arr > upper)
    if np.any(bad):
        first = float(arr[bad].flat[0]) if arr.ndim else float(arr)
        lo = "(" if lower_open else "["
        hi = ")" if upper_open else "]"
        u = f" {unit}" if unit and unit != "1" else ""
        loc = f" of {where}" if where else ""
        n_bad = int(np.count_nonzero(bad))
        count = f" ({n_bad} of {arr.size} values)" if arr.size > 1 else ""
        raise ModelError(
            f"{kind} {name!r}{loc} = {first!r}{u}{count} is outside its allowed domain "
            f"{lo}{lower:g}, {upper:g}{hi}{u}"
        )
