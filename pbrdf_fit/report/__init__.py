"""Self-contained HTML diagnostic reports (see :mod:`pbrdf_fit.report.html`)."""

from .figures import FIGURES
from .html import render_report, write_report
from .inputs import ReportInputs

__all__ = ["FIGURES", "ReportInputs", "render_report", "write_report"]
