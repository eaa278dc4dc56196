"""`hil compare` rows from recordings; `hil reproduce hapticmaster` against 002 Table 7.1."""

from __future__ import annotations

import csv
import io
import json
import math
import re
from dataclasses import replace
from pathlib import Path

import pytest
from click.testing import CliRunner

from hil.analysis.compare import (
    ComparisonRow,
    comparison_row,
    to_csv,
    to_json,
    to_markdown,
    to_text,
)
from hil.cli.main import cli
from hil.recording import CYCLE_TOPIC, ControllerCycle, Recorder, read_recording
from hil.sweep.matrix import (
    HAPTICMASTER_TABLE_7_1,
    MatrixResult,
    check_table_7_1,
    matrix_table,
    run_matrix,
)

RATE = 1000.0


def _record(
    path: Path, compensator: str, peak_um: float, dob: dict[str, float] | None,
    run: dict[str, str] | None = None,
) -> None:  # fmt: skip
    """2 s at 1 kHz, one reversal at 1 s; the position error is a 1 s-wide bump of peak_um at
    the reversal, the velocity error 1 mm/s there and 3 mm/s at t = 0.2 s (outside); ``run``:
    the run record (by default that of a completed run; none if empty)."""
    if run is None:
        run = {"cycles": "2000", "planned_cycles": "2000", "outcome": "completed"}
    resolved = {"controller_kind": "hapticmaster-pd", "compensator_kind": compensator, "dob": dob}
    metadata = {"trial": {"name": f"t-{compensator}", "resolved": json.dumps(resolved),
                          "rate_hz": repr(RATE), "mode": "lockstep"}}  # fmt: skip
    with Recorder(path, metadata=metadata) as rec:
        for k in range(2000):
            t = k / RATE
            error = peak_um * 1e-6 * math.exp(-(((t - 1.0) / 0.02) ** 2))
            ve = 0.001 if abs(t - 1.0) < 0.001 else (0.003 if abs(t - 0.2) < 0.001 else 0.0)
            rec.record(
                CYCLE_TOPIC,
                1_000_000_000 + k * 1_000_000,
                ControllerCycle(
                    cycle=k, t=t, ref_position=0.0, ref_velocity=0.05 if t < 1.0 else -0.05,
                    ref_acceleration=0.0, position=0.0, velocity=0.0, error=error,
                    velocity_error=ve, u_inertia=0.0, u_friction=0.0, u_feedback=0.0,
                    u_extra=0.0, u_total=0.0, u_sent=0.0, fresh=True, slack=math.nan,
                ),
            )  # fmt: skip
        if run:
            rec.add_metadata("run", run)


def test_a_row_per_recording_with_its_trial_and_its_errors(tmp_path: Path) -> None:
    _record(tmp_path / "a.mcap", "gms", 20.0, None)
    stopped = {"cycles": "2000", "planned_cycles": "5000", "outcome": "stopped",
               "stopped_by": "SIGINT"}  # fmt: skip
    _record(tmp_path / "b.mcap", "classic", 50.0, {"bandwidth": 20.0}, stopped)
    a = comparison_row(read_recording(tmp_path / "a.mcap"))
    b = comparison_row(read_recording(tmp_path / "b.mcap"))
    assert (a.trial, a.controller, a.compensator, a.cycles) == (
        "t-gms",
        "hapticmaster-pd",
        "gms",
        2000,
    )
    assert math.isnan(a.dob_hz) and b.dob_hz == 20.0
    assert a.peak_position_error_m == pytest.approx(20e-6, rel=1e-9)
    assert a.reversal_position_error_m == pytest.approx(20e-6, rel=1e-9)
    assert a.peak_velocity_error_m_per_s == pytest.approx(0.003)
    assert a.reversal_velocity_error_m_per_s == pytest.approx(0.001)  # the 0.2 s spike is outside
    assert a.reversal_count == 1 and not a.truncated
    # RMS of a Gaussian bump exp(-(t/tau)^2) over 2 s: peak * sqrt(tau sqrt(pi / 2) / 2 s)
    assert a.rms_position_error_m == pytest.approx(
        20e-6 * math.sqrt(0.02 * math.sqrt(math.pi / 2) / 2.0), rel=1e-3
    )
    md = to_markdown([a, b])
    assert "| t-gms | completed | hapticmaster-pd | gms | 20.0 |" in md
    assert "| t-classic | stopped | hapticmaster-pd | classic + DOB 20 Hz | 50.0 |" in md
    assert md.endswith(
        "Not completed (figures of what ran):\n"
        "- t-classic: STOPPED by the operator (SIGINT) after 2000 of 5000 cycles"
    )
    text = to_text([a, b]).splitlines()
    assert text[0].split()[:2] == ["trial", "outcome"]
    assert text[2].split()[:2] == ["t-classic", "stopped"]
    stopped_line = "STOPPED by the operator (SIGINT) after 2000 of 5000 cycles"
    assert text[-1] == f"not completed, t-classic: {stopped_line}"
    rows = list(csv.DictReader(io.StringIO(to_csv([a, b]))))
    assert [r["compensator"] for r in rows] == ["gms", "classic"]
    assert float(rows[1]["peak_position_error_m"]) == pytest.approx(50e-6, rel=1e-9)
    assert rows[0]["dob_hz"] == ""
    data = json.loads(to_json([a, b]))
    assert data[0]["dob_hz"] is None and data[1]["reversal_velocity_error_m_per_s"] == 0.001
    assert [(r["outcome"], rows[i]["outcome"]) for i, r in enumerate(data)] == [
        ("completed", "completed"), ("stopped", "stopped"),
    ]  # fmt: skip


def test_hil_compare_prints_every_format_and_fails_clearly(tmp_path: Path) -> None:
    _record(tmp_path / "a.mcap", "lugre", 30.0, None)
    runner = CliRunner()
    for flag, needle in (([], "lugre"), (["--markdown"], "| t-lugre |"), (["--csv"], "t-lugre,"),
                         (["--json"], '"compensator": "lugre"')):  # fmt: skip
        result = runner.invoke(cli, ["compare", str(tmp_path / "a.mcap"), *flag])
        assert result.exit_code == 0, result.output
        assert needle in result.output
    result = runner.invoke(cli, ["compare", str(tmp_path / "a.mcap"), str(tmp_path / "no.mcap")])
    assert result.exit_code != 0
    assert "no.mcap" in result.output and len(result.output.strip().splitlines()) == 1


def _results(values: dict[str, tuple[float, float]]) -> list[MatrixResult]:
    """MatrixResults whose measured figures are ``values[trial]`` = (um, mm/s)."""
    out = []
    for row in HAPTICMASTER_TABLE_7_1:
        um, mm_s = values[row.trial]
        measured = ComparisonRow(
            file="", trial=row.trial, controller="", compensator="", dob_hz=math.nan, cycles=1,
            truncated=False, outcome="completed", outcome_reason="",
            peak_position_error_m=um * 1e-6, rms_position_error_m=0.0,
            peak_velocity_error_m_per_s=0.0, reversal_count=3,
            reversal_position_error_m=um * 1e-6, reversal_velocity_error_m_per_s=mm_s * 1e-3,
        )  # fmt: skip
        out.append(MatrixResult(row, measured, 1.0))
    return out


def test_table_7_1_itself_keeps_every_ordering_it_states() -> None:
    document = {r.trial: (r.position_um, r.velocity_mm_s) for r in HAPTICMASTER_TABLE_7_1}
    checks = check_table_7_1(_results(document))
    assert len(checks) == 4 + 1 + 2 + 1 + 10
    assert all(c.holds for c in checks), [c.statement for c in checks if not c.holds]
    # a classic row that does not overcompensate breaks the ordering
    broken = dict(document, **{"hapticmaster-pd-classic": (43.0, 2.69)})
    failing = [c.statement for c in check_table_7_1(_results(broken)) if not c.holds]
    assert len(failing) == 1 and "classic has the largest" in failing[0]
    # a PD row 2.5x off the document fails its factor-2 check
    off = dict(document, **{"hapticmaster-pd-lugre": (19.0 * 2.5, 1.5)})
    failing = [c.statement for c in check_table_7_1(_results(off)) if not c.holds]
    assert any("LuGre position within a factor 2" in s for s in failing)
    table = matrix_table(_results(document), markdown=True)
    assert table.count("\n") == 8 and "| PD | one-sided arctan | 19.0 | 19 | 0.60 | 0.6 |" in table


def test_a_failed_trial_is_a_row_with_its_error(tmp_path: Path) -> None:
    [row] = [r for r in HAPTICMASTER_TABLE_7_1 if r.trial == "hapticmaster-pd-none"]
    bad = replace(row, trial="hapticmaster-no-such-trial")
    [result] = run_matrix([bad], tmp_path, jobs=1)
    assert result.measured is None and "unknown trial" in result.error
    assert "n/a" in matrix_table([result]) and "failed" in matrix_table([result])
    (tmp_path / "x.mcap").write_bytes(b"precious")
    clash = replace(row, trial="x")
    with pytest.raises(Exception, match="exists"):
        run_matrix([clash], tmp_path, jobs=1)
    assert (tmp_path / "x.mcap").read_bytes() == b"precious"


def test_reproduce_hapticmaster_keeps_the_orderings_of_table_7_1(tmp_path: Path) -> None:
    """The 002 matrix on the emulated HapticMaster, on the direct engine (which equals the
    lockstep engine bit for bit: tests/test_direct_engine.py) on a local Dask cluster of two
    workers: every ordering of Table 7.1 holds and each PD row is within a factor 2 of the
    document (velocity at the reversals); each trial's speed is printed."""
    args = ["reproduce", "hapticmaster", "--engine", "direct", "--jobs", "2"]
    result = CliRunner().invoke(cli, [*args, "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "FAILS" not in result.output, result.output
    assert result.output.count("holds ") == 18
    assert len(re.findall(r": done \(\d+\.\d s, \d+\.\d\dx\)", result.output)) == 7, result.output
    for row in HAPTICMASTER_TABLE_7_1:
        rec = read_recording(tmp_path / f"{row.trial}.mcap")
        assert not rec.truncated and len(rec.cycles) == 30000 and len(rec.truth) == 30000
        assert rec.metadata["trial"]["engine"] == "direct"
