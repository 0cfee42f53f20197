"""Measurement planning: which geometries and wavelengths the lab should measure next
(``pbrdf-fit plan RUN``; method in :mod:`pbrdf_fit.plan.design`)."""

from .design import GROUPS, METHOD, TARGET_THETA_DEG, Plan, greedy_design, plan_measurements
from .folder import CSV_COLUMNS, PLAN_DIR, plan_run_folder
from .instrument import Instrument, bistatic_angle_deg, candidate_geometries, load_instrument

__all__ = ["Instrument", "load_instrument", "candidate_geometries", "bistatic_angle_deg", "Plan",
           "plan_measurements", "greedy_design", "plan_run_folder", "GROUPS", "METHOD",
           "TARGET_THETA_DEG", "PLAN_DIR", "CSV_COLUMNS"]
