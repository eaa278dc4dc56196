"""Progress lines: a line every few seconds when piped, one rewritten line on a terminal, the
rate and the time to go measured from the start of the work; and a piped ``hil run`` prints
them."""

from __future__ import annotations

import io
import re
from pathlib import Path

import pytest
from click.testing import CliRunner

from hil.cli import progress as progress_module
from hil.cli.main import cli
from hil.cli.progress import PIPED_EVERY_S, ProgressLine, duration_text, time_to_go


class _Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> _Clock:
    fake = _Clock()
    monkeypatch.setattr(progress_module.time, "monotonic", fake)
    return fake


def test_piped_progress_is_a_line_every_few_seconds_with_a_true_time_to_go(clock: _Clock) -> None:
    """1000 cycles/s after a 3 s start-up (before the first update): the first line a second
    into the work, then one every PIPED_EVERY_S; the rate and the time to go are those of the
    work itself (the start-up does not count)."""
    out = io.StringIO()
    line = ProgressLine("trial", 20_000, "cycles", stream=out)
    clock.now += 3.0  # processes starting: no update yet
    started = clock.now
    for k in range(0, 20_001, 100):
        clock.now = started + k / 1000.0
        line.update(k)
    line.finish()
    lines = out.getvalue().splitlines()
    times = [1.0 + PIPED_EVERY_S * i for i in range(4)]  # 1, 6, 11, 16 s into the work
    assert len(lines) == len(times) + 1  # and the last one
    for text, t in zip(lines, times, strict=False):
        done = round(1000 * t)
        assert text == (
            f"trial: {done}/20000 cycles ({100 * done / 20_000:.0f} %), 1000 cycles/s, "
            f"{duration_text(20.0 - t)} to go"
        )
    assert lines[-1] == "trial: 20000/20000 cycles (100 %), 1000 cycles/s"
    assert "\r" not in out.getvalue()


def test_on_a_terminal_one_line_is_rewritten_in_place(clock: _Clock) -> None:
    out = _Terminal()
    line = ProgressLine("sweep", 10, "points", stream=out)
    for k in range(11):
        clock.now += 0.5
        line.update(k, failed=1 if k > 4 else 0)
    line.finish()
    text = out.getvalue()
    assert text.count("\n") == 1 and text.endswith("\n")  # ended once, by finish()
    rewrites = text.split("\r\x1b[K")[1:]
    assert len(rewrites) >= 8  # every 0.2 s at most; here one per update after the first second
    assert rewrites[-1].startswith("sweep: 10/10 points (100 %), 1 failed, 2 points/s")


def test_a_short_piped_job_prints_nothing_unless_asked(clock: _Clock) -> None:
    quiet, asked = io.StringIO(), io.StringIO()
    for out, always in ((quiet, False), (asked, True)):
        line = ProgressLine("reading x.mcap", 100.0, "%", stream=out)
        line.update(0.0)
        clock.now += 0.3
        line.update(100.0)
        line.finish(always=always)
    assert quiet.getvalue() == ""
    assert asked.getvalue() == "reading x.mcap: 100 %\n"


@pytest.mark.parametrize(
    ("seconds", "text"),
    [(4.24, "4.2 s"), (42.4, "42 s"), (185.0, "3 min 05 s"), (9000.0, "2.5 h")],
)
def test_durations_read_as_an_engineer_writes_them(seconds: float, text: str) -> None:
    assert duration_text(seconds) == text


def test_time_to_go_is_the_mean_rate_so_far() -> None:
    assert time_to_go(2, 7, 30.0) == ", 75 s to go"
    assert time_to_go(0, 7, 30.0) == time_to_go(7, 7, 30.0) == ""


def test_a_piped_hil_run_prints_progress_lines(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Output that is no terminal (CliRunner's, as a pipe or a CI log): progress lines on
    stderr, the summary on stdout. The first line is due FIRST_S into the work, then every
    PIPED_EVERY_S; both are shortened here so that a short trial shows several."""
    monkeypatch.setattr(progress_module, "FIRST_S", 0.0)
    monkeypatch.setattr(progress_module, "PIPED_EVERY_S", 1e-6)
    args = ["run", "hapticmaster-pd-none", "--engine", "direct", "--duration", "0.4",
            "--out", str(tmp_path / "r.mcap")]  # fmt: skip
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 0, result.output
    pattern = re.compile(r"^hapticmaster-pd-none: (\d+)/1000 cycles \((\d+) %\), \d+ cycles/s")
    done = [int(m.group(1)) for m in map(pattern.match, result.stderr.splitlines()) if m]
    assert len(done) >= 3 and done == sorted(done), result.stderr
    assert done[-1] == 1000 and "to go" in result.stderr.splitlines()[1]
    assert "recorded " in result.stdout and "cycles/s" not in result.stdout


def test_a_trial_that_fails_ends_its_progress_line_before_the_error(
    clock: _Clock, monkeypatch: pytest.MonkeyPatch
) -> None:
    """On a terminal the line is rewritten without a newline; a trial failing half-way must
    end it, or the error is printed at the end of the progress line."""
    from types import SimpleNamespace

    import hil.trial.direct
    from hil.cli.run_cmd import _execute
    from hil.cli.signals import OperatorStop
    from kernel.errors import BenchError

    def failing(prepared: object, *, progress: object, **_: object) -> None:
        for k in range(0, 600, 100):
            clock.now += 0.5
            progress(k)  # type: ignore[operator]
        raise BenchError("the drive went away")

    terminal = _Terminal()
    monkeypatch.setattr(progress_module.sys, "stderr", terminal)
    monkeypatch.setattr(hil.trial.direct, "run_direct", failing)
    prepared = SimpleNamespace(plan=SimpleNamespace(cycles=1000))
    with pytest.raises(BenchError):
        _execute(prepared, SimpleNamespace(name="t"), OperatorStop(), direct=True)  # type: ignore[arg-type]
    text = terminal.getvalue()
    assert "\r\x1b[Kt: 500/1000 cycles (50 %)" in text and text.endswith("\n"), repr(text)
