"""Analysis of trial recordings: pure metrics on numpy arrays and a report per recording.

* :mod:`hil.analysis.metrics`: position/velocity errors, errors around reversals and in the
  zero-velocity regions (by their recorded pattern), deadlines, jitter, feedback losses, bus
  load.
* :mod:`hil.analysis.report`: :func:`analyze`, a recording's metrics as an
  :class:`AnalysisResult` (:mod:`hil.analysis.result`; ``as_dict()`` is the JSON).
* :mod:`hil.analysis.text`: :func:`format_report`, the result as text for humans.
"""

from hil.analysis.report import analyze
from hil.analysis.result import AnalysisResult
from hil.analysis.text import format_report

__all__ = ["AnalysisResult", "analyze", "format_report"]
