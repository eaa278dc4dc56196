"""Recordings out to other tools, and CAN logs of other tools in.

* :mod:`hil.export.columns`: a topic's fields as named columns with their SI units.
* :mod:`hil.export.can_log`: the frames as python-can log files (ASC, BLF, CSV, MF4) through
  python-can's own writers, and python-can logs read back as the frames of a recording.
* :mod:`hil.export.tables`: every topic as a CSV or Parquet file, for pandas users.
* :mod:`hil.export.export`: ``hil export``'s formats, output paths and their checks.
* :mod:`hil.export.frames_analysis`: what a CAN log alone tells (``hil analyze FILE.asc``).
* :mod:`hil.export.errors`: the errors (all :class:`kernel.errors.BenchError`).
"""
