"""Sweeps: one base trial at many points (a grid of parameter values times seeds, with random
draws per point), their results as one table, and plots of it.

:mod:`hil.sweep.spec` reads sweep files, :mod:`hil.sweep.points` lists the points,
:mod:`hil.sweep.trials` turns them into checked trials, :mod:`hil.sweep.results` keeps the
results table (Parquet or CSV, resumable), :mod:`hil.sweep.plot` plots it. None of them runs
anything.
"""
