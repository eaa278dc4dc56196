"""Real time that knows its host: the pre-flight refuses a rate this host cannot wake a loop
for (before any process, bus or recording), holds a modest one under load; the loop's host
set-up says what Linux granted and what it refused; a realtime recording carries the
pre-flight, the set-up and the deadline statistics through a real MCAP file to ``hil
analyze``."""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from click.testing import CliRunner

from hil.analysis.report import analyze, format_report
from hil.bus.config import BusConfig
from hil.cli.main import cli
from hil.link.mode import Mode
from hil.recording import read_recording
from hil.recording.run_summary import REALTIME_METADATA
from hil.trial.emulator import EmulatedDriveProcess
from hil.trial.preflight import (
    LATE_FRACTION,
    STALL_PERIODS,
    RealtimeRefusedError,
    holds,
    run_preflight,
)
from hil.trial.prepare import prepare_trial
from hil.trial.runner import execute_trial
from hil.trial.spec import load_trial

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def starts(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """What a trial started: every bus opened and emulated drive entered (and still done)."""
    started: list[str] = []
    open_bus, enter_drive = BusConfig.open, EmulatedDriveProcess.__enter__

    def bus_opened(self: BusConfig, *args: Any, **kwargs: Any) -> Any:
        started.append("bus")
        return open_bus(self, *args, **kwargs)

    def drive_entered(self: EmulatedDriveProcess) -> EmulatedDriveProcess:
        started.append("emulated drive")
        return enter_drive(self)

    monkeypatch.setattr(BusConfig, "open", bus_opened)
    monkeypatch.setattr(EmulatedDriveProcess, "__enter__", drive_entered)
    return started


def test_the_preflight_refuses_50_khz_before_anything_starts(
    tmp_path: Path, starts: list[str]
) -> None:
    out = tmp_path / "kept.mcap"
    out.write_bytes(b"an earlier recording")
    args = [
        "run", "ballscrew-x-1mpm-none", "--mode", "realtime", "--rate", "50000",
        "--bitrate", "100000000",  # the frames fit (udp_loopback): the host is what is judged
        "--preflight-seconds", "0.1", "--out", str(out), "--force",
    ]  # fmt: skip
    result = CliRunner().invoke(cli, args)
    assert result.exit_code == 1, result.output
    (line,) = result.output.strip().splitlines()  # one line, no traceback
    assert line.startswith("Error: realtime pre-flight: this host cannot hold 50000 Hz"), line
    held = re.search(r"; (\d+) Hz held \(.*\): use --rate (\d+)$", line)
    assert held is not None, line
    assert held[1] == held[2] and 10 <= int(held[1]) < 50_000
    assert starts == []  # no bus, no emulated drive
    assert out.read_bytes() == b"an earlier recording"  # not overwritten


def _hogs(n: int) -> Iterator[subprocess.Popen[bytes]]:
    for _ in range(n):
        yield subprocess.Popen([sys.executable, "-c", "while True: pass"])


def test_the_preflight_holds_100_hz_with_every_core_busy() -> None:
    hogs = list(_hogs(len(os.sched_getaffinity(0))))
    try:
        preflight = run_preflight(100.0, 0.5)
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
    if not preflight.host.fifo:
        pytest.skip(
            f"normal scheduling on a saturated host promises nothing ({preflight.host.scheduler})"
        )
    assert preflight.holds, preflight.line()
    late = preflight.lateness
    assert late.cycles == 50
    assert late.p90_s <= LATE_FRACTION / 100.0 and late.max_s <= STALL_PERIODS / 100.0
    assert preflight.line().startswith("realtime pre-flight: this host holds 100 Hz")


def test_the_criterion_judges_the_figures_against_the_period() -> None:
    from hil.trial.preflight import Lateness

    on_time = Lateness(100, 1e-6, 2.4e-3, 5e-3, 19e-3)
    assert holds(100.0, on_time)  # p90 within 2.5 ms, latest within 20 ms
    assert not holds(100.0, Lateness(100, 1e-6, 2.6e-3, 5e-3, 19e-3))  # p90 over
    assert not holds(100.0, Lateness(100, 1e-6, 1e-6, 1e-6, 21e-3))  # one stall too long
    assert not holds(100.0, Lateness.of([]))  # nothing measured holds nothing


_CHILD = """
import gc, json, os, resource, sys
from hil.trial.realtime_host import realtime_host

def locked_kib():
    with open("/proc/self/status") as status:
        return next(int(l.split()[1]) for l in status if l.startswith("VmLck:"))

def state():
    return [os.sched_getscheduler(0), sorted(os.sched_getaffinity(0)), gc.isenabled(),
            locked_kib()]

def resident_kib():
    with open("/proc/self/status") as status:
        return next(int(l.split()[1]) for l in status if l.startswith("VmRSS:"))

import mmap
reserved = mmap.mmap(-1, 256 * 2**20)  # mapped, never touched (as thread stacks, arenas)

if sys.argv[1] == "unprivileged":
    resource.setrlimit(resource.RLIMIT_RTPRIO, (0, 0))
    resource.setrlimit(resource.RLIMIT_MEMLOCK, (64 * 1024, 64 * 1024))
    if os.geteuid() == 0:  # root: become nobody, without CAP_SYS_NICE and CAP_IPC_LOCK
        # (what nobody could not import later: the interpreter may live in root's home)
        import ctypes.util; ctypes.util.find_library("c")
        os.setgroups([]); os.setgid(65534); os.setuid(65534)
before, resident = state(), resident_kib()
with realtime_host(100.0, fifo=True) as host:
    inside = state()
after = state()
grown_kib = resident_kib() - resident
print(json.dumps({"host": host.__dict__, "before": before, "inside": inside, "after": after,
                  "grown_kib": grown_kib}))
"""


def _host_in_child(how: str) -> dict[str, Any]:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run(
        [sys.executable, "-c", _CHILD, how], capture_output=True, text=True, env=env,
        cwd=ROOT, timeout=30, check=True,
    )  # fmt: skip
    result: dict[str, Any] = json.loads(done.stdout)
    return result


def test_the_host_setup_says_refused_when_linux_refuses() -> None:
    got = _host_in_child("unprivileged")
    host, inside = got["host"], got["inside"]
    assert not host["fifo"] and host["scheduler"].startswith("SCHED_FIFO refused (")
    assert "RLIMIT_RTPRIO 0" in host["scheduler"] and "normal scheduling" in host["scheduler"]
    assert not host["locked"] and host["memory"].startswith("memory lock refused (")
    assert "RLIMIT_MEMLOCK 64 KiB" in host["memory"]
    assert inside[0] == os.SCHED_OTHER and inside[3] == 0  # what it says it did not get
    assert inside[2] is False and "off" in host["gc"]
    assert got["after"] == got["before"]  # undone on leaving
    if len(got["before"][1]) > 1:
        assert host["pinned"] and inside[1] == [max(got["before"][1])]


@pytest.mark.skipif(os.geteuid() != 0, reason="SCHED_FIFO and mlockall need root here")
def test_the_host_setup_says_granted_when_linux_grants() -> None:
    got = _host_in_child("privileged")
    host, inside = got["host"], got["inside"]
    assert host["fifo"] and host["scheduler"] == "SCHED_FIFO priority 40"
    assert inside[0] == os.SCHED_FIFO
    assert host["locked"] and host["memory"].startswith("memory locked as touched (")
    assert inside[3] > 256 * 1024  # the untouched mapping is locked too (as it is touched)
    assert got["after"] == got["before"]  # policy, affinity, gc, no page locked
    # ... without faulting in the 256 MiB never touched: they would stay resident for good
    assert got["grown_kib"] < 64 * 1024, got["grown_kib"]


RATE = 100.0
"""[Hz] a rate the HapticMaster's PD runs at with a slow lead (its 500 Hz pole needs more)."""


def _slow_trial(tmp_path: Path) -> Path:
    text = (ROOT / "hil/trial/presets/hapticmaster-pd-none.toml").read_text()
    text = text.replace("k = 3.16e5", "k = 2.0e3").replace("f_pole = 500.0", "f_pole = 40.0")
    path = tmp_path / "slow.toml"
    path.write_text(text)
    return path


def test_a_realtime_recording_carries_the_preflight_host_and_deadlines(tmp_path: Path) -> None:
    source = _slow_trial(tmp_path)
    spec = load_trial(str(source)).with_overrides(mode=Mode.REALTIME, rate=RATE, duration=0.2)
    out = tmp_path / "rt.mcap"
    prepared = prepare_trial(spec, output=out)
    preflight: Any = run_preflight(RATE, 0.1)
    if not preflight.holds:  # a saturated host without SCHED_FIFO: the trial refuses it
        with pytest.raises(RealtimeRefusedError):
            execute_trial(prepared, preflight=preflight)
        assert not out.exists()
        preflight = None  # then the expert's way
    result = execute_trial(prepared, preflight=preflight, skip_preflight=preflight is None)
    assert result.cycles == 20

    recording = read_recording(out)
    record = recording.metadata[REALTIME_METADATA]
    if preflight is not None:
        assert record["preflight_verdict"] == "holds"
        assert float(record["preflight_late_p99_s"]) == preflight.lateness.p99_s
        assert float(record["preflight_rate_hz"]) == RATE
    else:
        assert record["preflight_verdict"] == "skipped"
    assert int(record["cycles"]) == 20
    assert int(record["missed_deadlines"]) == result.missed_deadlines
    slack = recording.cycles["slack"]
    assert int(record["missed_deadlines"]) == int((slack < 0).sum())  # the cycles' own slack
    assert float(record["min_slack_s"]) == pytest.approx(float(slack.min()), abs=1e-9)
    late = [float(record[f"late_{q}_s"]) for q in ("p50", "p99", "max")]
    assert 0.0 <= late[0] <= late[1] <= late[2] < math.inf
    messages = [entry.message for entry in recording.log]
    host_line = next(m for m in messages if m.startswith("realtime host: "))
    assert record["host_scheduler"] in host_line and record["host_memory"] in host_line
    assert any(m.startswith("realtime pre-flight") for m in messages)

    report = analyze(recording)
    realtime = report.realtime
    assert realtime.preflight_verdict == record["preflight_verdict"]
    assert realtime.missed_deadlines == result.missed_deadlines
    assert realtime.late.max_s == late[2] and realtime.late.period_s == 1.0 / RATE
    assert realtime.host_scheduler == record["host_scheduler"]
    shown = {line[:20].strip(): line[20:] for line in format_report(report).splitlines()}
    assert shown["pre-flight"].startswith(record["preflight_verdict"])
    assert f"{result.missed_deadlines} missed deadlines" in shown["late wake-ups"]
    assert shown["realtime host"].startswith(record["host_cpu"])
