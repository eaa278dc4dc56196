"""Identify -> compensate -> evaluate on the emulated HapticMaster, and on its worn variant.

For each plant: ``hil identify friction-map`` and ``hil identify hysteresis`` (direct engine,
seed 1) into one parameter file, then 002's Table 7.1 reversal under PD with GMS and with LuGre
feedforward, once with the compensator built from the identified file and once from 002's
parameters (``hil/compensation/presets/hapticmaster-z.toml``). Prints each trial's peak and RMS
position error, the identified-over-002 ratios and the checks of issue 11: on the HapticMaster
the identified compensators' peak errors are within 20 % of 002's; on the worn plant (friction
no document gives) the identified ones beat 002's. Exits 1 if a check fails. The recordings and
parameter files go to a temporary folder (``--keep DIR`` to keep them).

    python bench/identify_closes_the_loop.py [--plant hapticmaster-z-worn] [--keep DIR]
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import time
import warnings
from dataclasses import replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hil.analysis.compare import comparison_row
from hil.identify.experiments import Setup, identify
from hil.identify.params_file import write_parameters
from hil.trial.direct import run_direct
from hil.trial.prepare import prepare_trial
from hil.trial.spec import load_trial

ROOT = Path(__file__).resolve().parents[1]
DOCUMENT = ROOT / "hil" / "compensation" / "presets" / "hapticmaster-z.toml"
PLANTS = ("hapticmaster-z", "hapticmaster-z-worn")
TRIALS = ("hapticmaster-pd-gms", "hapticmaster-pd-lugre")
WITHIN = 0.2
"""Issue 11: peak errors from identified parameters within 20 % of those from 002's."""


def identified_parameters(plant: str, folder: Path) -> Path:
    """The friction map and the presliding loop of ``plant`` identified into one file."""
    params = folder / f"{plant}.toml"
    for experiment in ("friction-map", "hysteresis"):
        started = time.monotonic()
        result = identify(experiment, Setup(plant=plant), engine="direct",
                          output=folder / f"{plant}-{experiment}.mcap")  # fmt: skip
        write_parameters(params, plant, result.sections)
        residuals = ", ".join(f"{k} {v:.3g}" for k, v in result.residuals.items())
        print(f"  {plant}: {experiment} identified in {time.monotonic() - started:.0f} s "
              f"({residuals})")  # fmt: skip
    return params


def peak_and_rms(trial: str, plant: str, parameters: Path, output: Path) -> tuple[float, float]:
    """Peak and RMS position error [m] of ``trial`` on ``plant`` with ``parameters``."""
    spec = replace(load_trial(trial).with_overrides(plant=plant), compensator={},
                   compensator_parameters=parameters)  # fmt: skip
    with warnings.catch_warnings():  # 002's parameters on the worn plant: meant, not a mistake
        warnings.filterwarnings("ignore", message=".*parameters identified on plant")
        prepared = prepare_trial(spec, output=output)
    row = comparison_row(run_direct(prepared, record=True).recording)  # the file's, in memory
    return row.peak_position_error_m, row.rms_position_error_m


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plant", choices=PLANTS, action="append")
    parser.add_argument("--keep", type=Path, default=None, help="keep the files in this folder")
    args = parser.parse_args()
    print(f"host {platform.node()}, {platform.python_implementation()} {platform.python_version()}")
    failed = 0
    with tempfile.TemporaryDirectory() as scratch:
        folder = args.keep or Path(scratch)
        folder.mkdir(parents=True, exist_ok=True)
        for plant in args.plant or PLANTS:
            params = identified_parameters(plant, folder)
            print(f"  {'trial':24} {'parameters':11} {'peak µm':>8} {'RMS µm':>7}")
            for trial in TRIALS:
                runs = {}
                for source, path in (("identified", params), ("002", DOCUMENT)):
                    out = folder / f"{plant}-{trial}-{source}.mcap"
                    runs[source] = peak_and_rms(trial, plant, path, out)
                    peak, rms = runs[source]
                    print(f"  {trial:24} {source:11} {peak * 1e6:8.1f} {rms * 1e6:7.1f}")
                ratio = runs["identified"][0] / runs["002"][0]
                if plant == "hapticmaster-z":
                    holds = abs(ratio - 1.0) <= WITHIN
                    claim = f"peak from identified within {WITHIN:.0%} of 002's"
                else:
                    holds = runs["identified"][0] < runs["002"][0]
                    claim = "peak from identified below 002's (friction no document gives)"
                failed += not holds
                print(f"  {'holds' if holds else 'FAILS'}: {plant}, {trial}: {claim} "
                      f"(ratio {ratio:.2f})")  # fmt: skip
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
