"""The suitability tests of the source paper (§4), made automatic: T0–T3 and their report."""

from .suitability import (
    CheckResult,
    SuitabilityReport,
    run_suitability,
    t0_index_plausibility,
    t1_reference_dhr,
    t2_interpolated_dhr,
    t2_score,
    t3_emission_polarization,
    t3_score,
)

__all__ = ["SuitabilityReport", "CheckResult", "run_suitability", "t0_index_plausibility",
           "t1_reference_dhr", "t2_interpolated_dhr", "t3_emission_polarization", "t2_score",
           "t3_score"]
