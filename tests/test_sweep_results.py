"""Sweep results: rows with the swept values and every metric in SI, Parquet and CSV round
trips with stable types, resuming, refusing another sweep's file, atomic writes."""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import hil
from hil.analysis.result import (
    AnalysisResult,
    BusLoad,
    Integrity,
    Jitter,
    Outcome,
    RecorderCounts,
    ReversalError,
    ReversalErrors,
    Timing,
    TrackingErrors,
    ZeroVelocityError,
    ZeroVelocityErrors,
)
from hil.sweep import results as results_module
from hil.sweep.points import sweep_points
from hil.sweep.results import (
    ResultsTable,
    error_line,
    load_done,
    metric_columns,
    read_results,
    result_row,
    results_schema,
    write_results,
)
from hil.sweep.spec import Sweep, load_sweep
from kernel.errors import ConfigError


def _result(peak: float) -> AnalysisResult:
    """A result with every kind of field: numbers, None, counts, flags, text, a reversal."""
    reversal = ReversalError(
        t_s=3.0, direction=1, peak_error_m=peak / 2, t_peak_s=3.01,
        peak_velocity_error_m_per_s=2e-3,
    )  # fmt: skip
    return AnalysisResult(
        file="x.mcap",
        outcome=Outcome(
            kind="completed", text="completed: 30000 of 30000 cycles", reason="",
            stopped_by=None, planned_cycles=30000, emcy_code=None, emcy_meaning=None,
        ),
        integrity=Integrity(
            truncated=False, problem="", cycles=30000, truth_cycles=30000, frames=90000,
            duration_s=12.0,
        ),
        tracking=TrackingErrors(
            peak_position_error_m=peak, rms_position_error_m=peak / 3,
            peak_velocity_error_m_per_s=4e-3,
        ),
        reversals=ReversalErrors(
            window_s=0.1, count=1, worst_error_m=peak / 2, worst_t_s=3.0,
            peak_velocity_error_m_per_s=2e-3, each=(reversal,),
        ),
        zero_velocity=ZeroVelocityErrors(
            window_s=0.1, count=1, worst_error_m=peak / 2, worst_pattern="P2N",
            each=(ZeroVelocityError(start_s=2.999, end_s=3.001, pattern="P2N",
                                    peak_error_m=peak / 2, t_peak_s=3.01),),
        ),
        timing=Timing(
            missed_deadlines=0, min_slack_s=None, stale_feedback_cycles=0, longest_stale_run=0,
            cycle_jitter_source="slack", cycle_jitter=Jitter(period_s=4e-4, p50_s=1e-6),
            sync_frames=30000, sync_jitter=Jitter(),
        ),
        mode="lockstep",
        engine="direct",
        rate_hz=2500.0,
        bus=BusLoad(
            time_base="simulated", bitrate_bit_per_s=1_000_000, duration_s=12.0,
            bits_worst=1000, bits_nominal=900, bits_per_s_worst=None, bits_per_s_nominal=75.0,
            load_worst=0.3, load_nominal=None,
        ),
        recorder=RecorderCounts(written=10, dropped=0, rejected=None),
    )  # fmt: skip


def _sweep(tmp_path: Path, extra: str = "", draw_seed: int = 0) -> Sweep:
    path = tmp_path / "res.toml"
    path.write_text(
        f'base = "hapticmaster-pd-gms"\nseed = [1, 2]\ndraw_seed = {draw_seed}\n[grid]\n'
        '"compensator.gms.attraction" = [5e3, 1e4]\n"reference.cycles" = [1]\n'
        '"compensator.gms.stiffnesses" = [[1e7, 1e6, 2e5, 5e4]]\n'
        '"controller.derivative" = ["tacho"]\n' + extra + "[random]\n"
        '"reference.acceleration" = {uniform = [0.09, 0.11]}\n',
        encoding="utf-8",
    )
    return load_sweep(str(path))


def _rows(sweep: Sweep) -> list[dict[str, object]]:
    points = sweep_points(sweep)
    rows = [
        result_row(sweep, p, engine="direct", wall_time_s=1.5 + i, result=_result(1e-5 * (i + 1)))
        for i, p in enumerate(points[:3])
    ]
    failure = RuntimeError("the drive faulted:\n  following error")
    rows.append(result_row(sweep, points[3], engine="direct", wall_time_s=0.25, error=failure))
    return rows


def test_a_row_has_the_swept_values_and_every_metric_in_si(tmp_path: Path) -> None:
    sweep = _sweep(tmp_path)
    ok, _, _, failed = _rows(sweep)
    assert list(ok)[:6] == [
        "point", "compensator.gms.attraction", "reference.cycles",
        "compensator.gms.stiffnesses", "controller.derivative", "seed",
    ]  # fmt: skip
    assert ok["compensator.gms.attraction"] == 5e3 and ok["seed"] == 1
    assert ok["reference.cycles"] == 1
    assert ok["compensator.gms.stiffnesses"] == "[10000000.0,1000000.0,200000.0,50000.0]"
    assert 0.09 <= ok["reference.acceleration"] <= 0.11
    assert ok["status"] == "ok" and ok["error"] == "" and ok["engine"] == "direct"
    assert ok["software_version"] == hil.__version__ and ok["wall_time_s"] == 1.5
    assert ok["point_key"] == sweep_points(sweep)[0].key
    assert ok["tracking.peak_position_error_m"] == 1e-5
    assert ok["reversals.worst_error_m"] == 5e-6 and ok["reversals.count"] == 1
    assert ok["timing.cycle_jitter.period_s"] == 4e-4 and ok["timing.sync_jitter.p99_s"] is None
    assert ok["recording.mode"] == "lockstep" and ok["recording.rate_hz"] == 2500.0
    assert ok["bus.time_base"] == "simulated" and ok["integrity.truncated"] is False
    assert "reversals.each" not in ok
    assert ok["zero_velocity.count"] == 1 and ok["zero_velocity.worst_pattern"] == "P2N"
    assert ok["zero_velocity.worst_error_m"] == 5e-6 and "zero_velocity.each" not in ok
    assert failed["status"] == "error"
    assert failed["error"] == "RuntimeError: the drive faulted: following error"
    assert all(failed[c] is None for c in metric_columns())
    columns = metric_columns()
    assert columns["tracking.peak_position_error_m"] == pa.float64()
    assert columns["integrity.cycles"] == pa.int64() and columns["bus.time_base"] == pa.string()
    assert columns["zero_velocity.worst_pattern"] == pa.string()
    assert columns["outcome.kind"] == pa.string() and columns["outcome.emcy_code"] == pa.int64()
    assert ok["outcome.kind"] == "completed" and ok["outcome.planned_cycles"] == 30000
    assert error_line(ConfigError("f.toml", "k", "x")) == "f.toml: 'k': x"
    with pytest.raises(ValueError, match="a result or an error"):
        result_row(sweep, sweep_points(sweep)[0], engine="direct", wall_time_s=0.0)


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_results_round_trip_with_stable_types(tmp_path: Path, suffix: str) -> None:
    sweep = _sweep(tmp_path)
    rows = _rows(sweep)
    path = tmp_path / f"out{suffix}"
    write_results(path, rows, sweep)
    again = read_results(path, sweep)
    assert again == rows
    assert [type(again[0][k]) for k in ("point", "seed", "reference.cycles")] == [int] * 3
    assert type(again[0]["compensator.gms.attraction"]) is float
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temp file
    if suffix == ".parquet":
        schema = pq.read_schema(path)
        assert schema.field("seed").type == pa.int64()
        assert schema.field("compensator.gms.attraction").type == pa.float64()
        assert schema.field("tracking.peak_position_error_m").type == pa.float64()
        assert schema.field("error").type == pa.string()
        assert schema.names == results_schema(sweep).names


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_resume_skips_the_points_done_and_retries_the_failed(tmp_path: Path, suffix: str) -> None:
    sweep = _sweep(tmp_path)
    path = tmp_path / f"out{suffix}"
    table = ResultsTable(path, sweep)
    assert table.done() == {} and len(table.pending()) == 4
    rows = _rows(sweep)
    for row in reversed(rows):  # added out of order, written in point order
        table.add(row)
    table.write()
    assert [r["point"] for r in read_results(path, sweep)] == [0, 1, 2, 3]
    points = sweep_points(sweep)
    done = load_done(path, sweep)
    assert sorted(done) == sorted(p.key for p in points[:3])
    assert done[points[1].key]["tracking.peak_position_error_m"] == 2e-5
    resumed = ResultsTable(path, sweep)
    assert [p.index for p in resumed.pending()] == [3]  # the errored point runs again
    resumed.add(
        result_row(sweep, points[3], engine="direct", wall_time_s=2.0, result=_result(7e-6))
    )
    resumed.write()
    assert len(load_done(path, sweep)) == 4
    assert load_done(tmp_path / f"none{suffix}", sweep) == {}
    # other draws (another draw_seed): the same keys, but no point is done
    assert ResultsTable(path, _sweep(tmp_path, draw_seed=5)).done() == {}


def test_a_file_of_other_columns_is_refused_and_kept(tmp_path: Path) -> None:
    sweep = _sweep(tmp_path)
    path = tmp_path / "out.parquet"
    write_results(path, _rows(sweep), sweep)
    before = path.read_bytes()
    other = _sweep(tmp_path, extra='"reference.stroke" = [0.2]\n')
    with pytest.raises(ConfigError) as caught:
        ResultsTable(path, other)
    message = str(caught.value)
    assert caught.value.key == "--out" and "\n" not in message
    assert "missing: reference.stroke; unexpected: -" in message
    assert path.read_bytes() == before
    csv_path = tmp_path / "out.csv"
    write_results(csv_path, _rows(sweep), sweep)
    with pytest.raises(ConfigError, match=r"missing: reference\.stroke"):
        load_done(csv_path, other)


def test_only_parquet_or_csv(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"out\.json: '--out': a results file ending in"):
        ResultsTable(tmp_path / "out.json", _sweep(tmp_path))


def test_an_interrupted_write_leaves_the_previous_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    sweep = _sweep(tmp_path)
    path = tmp_path / "out.parquet"
    rows = _rows(sweep)
    write_results(path, rows[:2], sweep)

    def interrupted(table: object, where: Path) -> None:
        Path(where).write_bytes(b"PAR1 half a file")
        raise KeyboardInterrupt

    monkeypatch.setattr(results_module.pq, "write_table", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_results(path, rows, sweep)
    monkeypatch.undo()
    assert read_results(path, sweep) == rows[:2]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.parquet", "res.toml"]


def test_rows_of_another_fingerprint_are_not_done(tmp_path: Path) -> None:
    """A row made from another sweep text, base trial or engine runs again."""
    from hil.sweep.results import ResultsTable, fingerprint, result_row

    sweep = _sweep(tmp_path)
    direct, lockstep = fingerprint(sweep, "direct"), fingerprint(sweep, "lockstep")
    assert direct != lockstep and len(direct) == 16
    path = tmp_path / "r.csv"
    table = ResultsTable(path, sweep, direct)
    for point in table.points:
        table.add(result_row(sweep, point, engine="direct", wall_time_s=1.0,
                             result=_result(1e-5), fingerprint=direct))  # fmt: skip
    table.write()
    assert ResultsTable(path, sweep, direct).pending() == []
    assert len(ResultsTable(path, sweep, lockstep).pending()) == len(table.points)
