"""Identify -> compensate -> evaluate on the emulated HapticMaster (issue 11's closing the loop),
in the suite's time: a friction map of 7 velocities with its stroke run at 0.04 m/s, a presliding
loop of a given amplitude (no break-away probe), then 002's Table 7.1 reversal under PD with GMS
and with LuGre feedforward from the identified file against 002's parameters (direct engine).
``bench/identify_closes_the_loop.py`` runs the full experiments, on the worn plant too."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hil.identify.experiments import Setup, identify
from hil.identify.params_file import write_parameters
from hil.trial.direct import run_direct
from hil.trial.prepare import prepare_trial
from hil.trial.spec import load_trial

VELOCITIES = [3e-4, 1e-3, 2.5e-3, 6e-3, 0.02, 0.06, 0.15]  # m/s: a decade and more each side of vs
LOOP_AMPLITUDE = 34.0  # N: below the 38 N break-away at 0 m (the probe's rule gives 34.2 N)


@pytest.fixture(scope="module")
def identified(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The HapticMaster's friction curve and presliding elements, identified into one file."""
    folder = tmp_path_factory.mktemp("closing")
    params = folder / "hapticmaster-z.toml"
    fast_map = Setup(options={"velocities": VELOCITIES, "map_velocity": 0.04})
    loop = Setup(options={"amplitude": LOOP_AMPLITUDE})
    for experiment, setup in (("friction-map", fast_map), ("hysteresis", loop)):
        result = identify(experiment, setup, engine="direct", output=folder / f"{experiment}.mcap")
        write_parameters(params, "hapticmaster-z", result.sections)
    return params


def _peak_error(trial: str, parameters: Path | None) -> float:
    spec = load_trial(trial)
    if parameters is not None:
        spec = replace(spec, compensator={}, compensator_parameters=parameters)
    run = run_direct(prepare_trial(spec))
    return float(np.max(np.abs(run.recording.cycles["error"])))


@pytest.mark.parametrize("trial", ["hapticmaster-pd-gms", "hapticmaster-pd-lugre"])
def test_compensators_from_identified_parameters_match_those_from_002s(
    trial: str, identified: Path
) -> None:
    """Peak position errors within 20 % of those with 002's parameters (16.5 and 20.9 um). A
    GMS whose last element the loop never saturated, left at the fit's 218 N, gave 92 um."""
    ours, documents = _peak_error(trial, identified), _peak_error(trial, None)
    assert ours == pytest.approx(documents, rel=0.2), (ours, documents)
