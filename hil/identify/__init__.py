"""Identification: from a drive's (or a recording's) motion to compensator parameters.

Experiments (friction map, break-away, presliding hysteresis, FRF, rigid body) run on the bench
like trials; the fits read SI arrays and return the parameters in the form of
``hil/compensation/presets/PLANT.toml``.
"""
