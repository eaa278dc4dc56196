"""The supervision in the engines: a limit of the ``[limits]`` table trips the trial at the
same cycle on the direct engine and on the bus (lockstep), the drive gets its quick stop then
its disable (on the wire: controlword 0x0002, then 0x0006), the reason (limit, value, cycle) is
the run's ``aborted`` and the log's, and ``hil run`` exits non-zero with it on one line; the
soft start and the slew limit shape the force the drive applies (its truth), while ``u_total``
keeps what the law asked; ``[limits]`` is read strictly."""

from __future__ import annotations

import math
import time
from pathlib import Path

import can
import numpy as np
import pytest
from click.testing import CliRunner

from hil.bus import BusConfig
from hil.bus.wrappers import ForwardingBus
from hil.cli.main import cli
from hil.link.cia402 import CiA402Link
from hil.link.cyclic import CyclicMaster, Mode, TripError, stop_drives
from hil.link.pdo_plan import COMPACT
from hil.link.port import FramePort
from hil.recording import NO_CYCLE, read_recording
from hil.recording.log_topic import LogLevel
from hil.reference.factory import build_reference
from hil.trial.direct import run_direct
from hil.trial.prepare import prepare_trial
from hil.trial.runner import run_trial
from hil.trial.spec import BusSpec, TrialSpec, load_trial, trial_names, trial_path
from kernel.errors import ConfigError
from protocols.cia402 import PowerState
from tests.bench_support import drive_process, drive_thread

QUICK_STOP = bytes.fromhex("2b40600002000000")  # SDO download 0x6040 = 0x0002 (node 1)
SHUTDOWN = bytes.fromhex("2b40600006000000")  # SDO download 0x6040 = 0x0006


def _trial_file(tmp_path: Path, name: str, limits: str) -> Path:
    """A shipped trial with a ``[limits]`` table added."""
    text = trial_path(name).read_text(encoding="utf-8") + "\n[limits]\n" + limits
    path = tmp_path / f"{name}-limited.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _spec(tmp_path: Path, name: str, limits: str, duration: float) -> TrialSpec:
    return load_trial(str(_trial_file(tmp_path, name, limits))).with_overrides(duration=duration)


def test_a_following_error_beyond_its_limit_trips_both_engines_at_the_same_cycle_with_a_quick_stop(
    tmp_path: Path,
) -> None:
    """002's PD without compensation lags by up to 159 µm: a 50 µm limit trips it."""
    spec = _spec(tmp_path, "hapticmaster-pd-none", "following_error = 5e-5\n", duration=0.2)
    in_process = run_direct(prepare_trial(spec, output=tmp_path / "d.mcap"), truth=True)
    direct = in_process.result
    bus = run_trial(spec, output=tmp_path / "b.mcap")
    assert bus.aborted == direct.aborted
    assert bus.aborted.startswith("supervision: node 1: following error ")
    assert bus.aborted.endswith(f"beyond 50.00 µm (limits.following_error) at cycle {bus.cycles}")
    assert bus.cycles == direct.cycles < bus.planned_cycles
    recording = read_recording(bus.output)
    errors, sent = recording.cycles["error"], recording.cycles["u_sent"]
    # every cycle sent within the limit; the one that tripped is recorded too, with what
    # tripped it (its error beyond the limit) and nothing sent (the quick stop's zero), on
    # both engines alike
    assert len(errors) == bus.cycles + 1 and np.all(np.abs(errors[:-1]) <= 5e-5)
    assert abs(errors[-1]) > 5e-5 and sent[-1] == 0.0
    assert recording.cycles["cycle"][-1] == bus.cycles
    np.testing.assert_array_equal(in_process.recording.cycles["error"], errors)
    assert recording.metadata["run"]["aborted"] == bus.aborted
    assert any(e.level is LogLevel.ERROR and bus.aborted in e.message for e in recording.log)
    # on the wire, after the last cycle's command: the quick stop, then the disable
    frames = recording.frames
    sdo = [
        (i, bytes(frames["data"][i]))
        for i in range(len(frames))
        if frames["id"][i] == 0x601 and frames["direction"][i] == "tx"
    ]
    quick = [i for i, data in sdo if data == QUICK_STOP]
    shutdown = [i for i, data in sdo if data == SHUTDOWN]
    assert len(quick) == 1 and shutdown and shutdown[-1] > quick[0]
    last_cycle = int(np.flatnonzero(frames["cycle"] == bus.cycles - 1)[0])
    assert quick[0] > last_cycle
    # the frames of a cycle are its own exchange: one SYNC for each recorded cycle (the one
    # that tripped too), the quick stop's SYNCs and SDOs belong to no cycle (the shut-down),
    # so that the lockstep bus load counts the cycles' frames over the cycles' time
    tagged = frames["cycle"]
    syncs = (frames["id"] == 0x080) & (frames["direction"] == "tx")
    np.testing.assert_array_equal(tagged[syncs & (tagged != NO_CYCLE)], recording.cycles["cycle"])
    assert np.all(tagged[quick[0] :] == NO_CYCLE)
    states = [e.message for e in recording.log if e.name == "node 1"]
    assert any("-> QUICK_STOP_ACTIVE" in s for s in states), states
    # the direct engine stops its drive the same way: quick stop, cycles while it brakes
    states = [e.message for e in in_process.recording.log if e.name == "node 1"]
    assert any("-> QUICK_STOP_ACTIVE" in s for s in states), states
    assert len(in_process.recording.truth) > direct.cycles + 5  # the drive cycled on
    # with the same plant truth, bit for bit: a cycle of zero torque, then the quick stop's
    # braking (the bus may see its end one event-driven statusword later)
    braked, on_bus = in_process.recording.truth, recording.truth
    assert len(braked) <= len(on_bus) <= len(braked) + 1
    for name in ("motor_position", "load_velocity", "commanded_torque"):
        np.testing.assert_array_equal(on_bus[name][: len(braked)], braked[name])


def test_a_two_axis_trip_records_the_tripping_cycle_of_both_axes(tmp_path: Path) -> None:
    """001's circle with a following-error limit one axis passes first: the cycle that tripped
    is recorded for both axes (each with its own terms of that cycle), nothing sent."""
    spec = _spec(tmp_path, "xy-circle-2mmps-none", "following_error = 2e-7\n", duration=0.5)
    run = run_direct(prepare_trial(spec, output=tmp_path / "xy.mcap"))
    assert run.result.aborted.startswith("supervision: node ")
    cycles = run.recording.cycles
    last = cycles["cycle"] == run.result.cycles
    assert sorted(cycles["node_id"][last].tolist()) == [1, 2]
    assert np.all(cycles["u_sent"][last] == 0.0)
    tripped = int(run.result.aborted.split("node ")[1].split(":")[0])
    beyond = np.abs(cycles["error"][last & (cycles["node_id"] == tripped)])
    assert beyond[0] > 2e-7
    for node in (1, 2):  # each axis' own reference of that cycle, not its last cycle's again
        refs = cycles["ref_position"][cycles["node_id"] == node]
        assert refs[-1] != refs[-2], node


def test_hil_run_exits_non_zero_with_the_trips_reason_on_one_line(tmp_path: Path) -> None:
    path = _trial_file(tmp_path, "hapticmaster-pd-none", "velocity = 0.005\n")
    out = tmp_path / "v.mcap"
    result = CliRunner().invoke(
        cli, ["run", str(path), "--engine", "direct", "--duration", "0.3", "--out", str(out)]
    )
    assert result.exit_code == 1, result.output
    line = next(x for x in result.output.splitlines() if x.startswith("Error:"))
    assert "supervision: node 1: velocity " in line and "beyond 5.00 mm/s (limits.velocity)" in line
    assert "Traceback" not in result.output and out.exists()


def test_the_soft_start_and_the_slew_limit_shape_what_the_drive_applies(tmp_path: Path) -> None:
    """002's reversal with the classic compensator asks 44 N from the first cycle: a
    slew limit of 2000 N/s (0.8 N a cycle) ramps it in; the drive applies the shaped force
    (its truth, within a per mille of the rated torque) and ``u_total`` keeps the law's."""
    limits = "force_slew = 2000.0\nsoft_start = 0.05\n"
    spec = _spec(tmp_path, "hapticmaster-pd-classic", limits, duration=0.2)
    trial = prepare_trial(spec, output=tmp_path / "s.mcap")
    run = run_direct(trial, truth=True)
    assert run.result.aborted == ""
    c = run.recording.cycles
    sent, asked = c["u_sent"], c["u_total"]
    step = 2000.0 / trial.plan.rate
    assert np.max(np.abs(np.diff(sent))) <= step * (1 + 1e-12) and abs(sent[0]) <= step
    assert abs(asked[0]) > 40.0 and np.sum(sent != asked) > 40  # it asked more than was sent
    assert np.max(np.abs(sent - asked)) > 30.0
    truth = run.recording.truth
    lead = 0.0102  # m/rev: the HapticMaster's (the trial's plant)
    applied = truth["commanded_torque"] * 2.0 * math.pi / lead  # N at the nut
    rated = 0.136 * 2.0 * math.pi / lead / 1000.0  # one per mille of the rated torque, N
    # drive cycle n applies the command controller cycle n - 1 sent
    assert np.max(np.abs(applied[1 : len(sent)] - sent[:-1])) <= rated


def test_the_limits_table_is_read_strictly(tmp_path: Path) -> None:
    def refused(limits: str) -> ConfigError:
        with pytest.raises(ConfigError) as err:
            load_trial(str(_trial_file(tmp_path, "ballscrew-x-pid-none", limits)))
        assert err.value.source.endswith("ballscrew-x-pid-none-limited.toml")
        return err.value

    assert refused("folowing_error = 1e-3\n").key in ("limits.folowing_error", "limits")
    assert refused("stale_cycles = 2.5\n").key == "limits.stale_cycles"
    assert refused("following_error = 0.0\n").key == "limits.following_error"
    assert refused("missed_fraction = 1.5\n").key == "limits.missed_fraction"
    assert refused('velocity = "fast"\n').key == "limits.velocity"
    given = load_trial(str(_trial_file(tmp_path, "ballscrew-x-pid-none", "stale_cycles = 3\n")))
    prepared = prepare_trial(given, output=tmp_path / "p.mcap").spec.limits
    assert prepared["stale_cycles"] == 3
    # the defaults: 10 % of the sine's 20 mm span; the 000 structure's 1 m/min sine
    assert prepared["following_error"] == pytest.approx(2e-3)
    assert prepared["velocity"] == pytest.approx(
        1.25 * 0.0166667 + 10 / 2000 * 7492.7 / 2470.13, rel=1e-3
    )


def test_a_drive_on_a_bus_needs_the_limits_no_plant_gives(tmp_path: Path) -> None:
    real = BusSpec(interface="virtual")
    spec = load_trial("ballscrew-x-pid-none").with_overrides(bus=real, rate=2000.0)
    with pytest.raises(ConfigError) as err:
        prepare_trial(spec, output=tmp_path / "r.mcap")
    assert err.value.key == "limits.velocity" and "[bus]" in err.value.expected


@pytest.mark.parametrize("name", [n for n in trial_names() if n.startswith(("ballscrew", "xy"))])
def test_the_ball_screw_and_xy_trials_keep_their_references_inside_position_limits(
    name: str,
) -> None:
    """Every ball-screw and XY trial has the drive's software limits, and its reference (every
    axis') stays inside them by more than twice its default following-error limit, so that a
    trip at that limit leaves the drive's limit as far again."""
    spec = load_trial(name)
    assert spec.position_limits is not None
    low, high = spec.position_limits
    reference = build_reference(spec.reference_kind, spec.reference, spec.source)
    axes = [reference.path.axis(i) for i in range(2)] if spec.axes else [reference]
    for axis in axes:
        t = np.arange(0.0, axis.duration, 0.01)
        x = np.array([axis.sample(ti).position for ti in t])
        span = float(x.max() - x.min())
        following = max(1e-3, 0.1 * span)
        assert low + 2 * following < x.min() and x.max() < high - 2 * following


class _LosesOneAnswer(ForwardingBus):
    """Loses the first TPDO1 of node 1 received once :attr:`armed` (a late answer: the
    real-time cycle's wait ends before it)."""

    def __init__(self, inner: can.BusABC) -> None:
        super().__init__(inner)
        self.armed, self.lost = False, 0

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        msg, filtered = super()._recv_internal(timeout)
        if self.armed and not self.lost and msg is not None and msg.arbitration_id == 0x181:
            self.lost += 1
            return None, filtered
        return msg, filtered


def test_one_unanswered_cycle_of_the_quick_stop_does_not_end_it() -> None:
    """After a trip, the quick stop's cycles go on until the drive has left QUICK STOP ACTIVE:
    one answer lost (its cycle's wait, 5 ms here as a real-time cycle's fraction of a period,
    ends before it) is no dead drive, whose silence is ``MIN_SILENCE``. The axis is at rest:
    the drive's quick stop (0x605A = 2) ends in SWITCH ON DISABLED within a few cycles."""
    with (
        drive_thread() as (channel, nodes),
        _LosesOneAnswer(
            can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        ) as bus,
    ):
        port = FramePort(bus)
        link = CiA402Link(port, 1, sync_loss_cycles=2500)
        master = CyclicMaster(port, [link], period=1.0 / 2500, feedback_timeout=0.005)
        link.connect()
        link.configure(1.0 / 2500)
        link.enable()

        def controller(k: int, feedback: object) -> list[float]:
            if k == 20:
                bus.armed = True
                raise TripError("supervision: test")
            return [0.0]

        stats = master.run(controller, 1000)
        state = nodes[0].power_state
        stop_drives([link])
    assert stats.aborted == "supervision: test" and stats.cycles == 20
    assert bus.lost == 1
    assert state is PowerState.SWITCH_ON_DISABLED, state


def test_a_drive_that_faults_ends_the_cycles_with_a_quick_stop_of_the_other_axis() -> None:
    """Two axes on one bus (the XY stage): axis 1 driven past its software limit (0.1 mm)
    faults, EMCY 0x8612; axis 2, holding still, gets its quick stop (0x605A = 2: at rest it
    ends in SWITCH ON DISABLED) instead of being left enabled, its torque on, until the
    caller's disable."""
    rate = 2000.0
    with (
        drive_thread("xy-stage") as (channel, nodes),
        can.Bus(interface="virtual", channel=channel, receive_own_messages=False) as bus,
    ):
        port = FramePort(bus)
        links = [CiA402Link(port, n, plan=COMPACT, sync_loss_cycles=4000) for n in (1, 2)]
        master = CyclicMaster(port, links, period=1.0 / rate)
        for link, limits in zip(links, ((-1e-4, 1e-4), None), strict=True):
            link.connect()
            link.configure(1.0 / rate, limits)
            link.enable()
        stats = master.run(lambda k, fb: [3000.0, 0.0], 2000)
        states = [node.power_state for node in nodes]
        stop_drives(links)
    assert "node 1: drive faulted" in stats.aborted and "EMCY 0x8612" in stats.aborted
    assert 0 < stats.cycles < 2000
    # axis 1 in its fault (its reaction may still brake), axis 2 stopped, not left enabled
    assert states[0] in (PowerState.FAULT, PowerState.FAULT_REACTION_ACTIVE), states
    assert states[1] in (PowerState.QUICK_STOP_ACTIVE, PowerState.SWITCH_ON_DISABLED), states


class _SentLog(ForwardingBus):
    """Keeps the CAN-ID of every frame sent, in order, and when it went out."""

    def __init__(self, inner: can.BusABC) -> None:
        super().__init__(inner)
        self.sent: list[int] = []
        self.times: list[float] = []  # [s, perf_counter]

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.sent.append(msg.arbitration_id)
        self.times.append(time.perf_counter())
        super().send(msg, timeout)


def test_a_trip_puts_zero_torque_in_force_on_every_drive_before_any_quick_stop_sdo() -> None:
    """The quick stops go out by SDO, one drive after the other (each waits for its answer,
    0.5 s for a dead drive): before the first, every drive has its zero-torque RPDO and a
    SYNC that puts it in force (the XY trials' compact mapping carries no controlword)."""
    rate = 2000.0
    with (
        drive_thread("xy-stage") as (channel, nodes),
        _SentLog(can.Bus(interface="virtual", channel=channel, receive_own_messages=False)) as bus,
    ):
        port = FramePort(bus)
        links = [CiA402Link(port, n, plan=COMPACT, sync_loss_cycles=4000) for n in (1, 2)]
        master = CyclicMaster(port, links, period=1.0 / rate)
        for link in links:
            link.connect()
            link.configure(1.0 / rate)
            link.enable()
        start = len(bus.sent)

        def controller(k: int, feedback: object) -> list[float]:
            if k == 50:
                raise TripError("supervision: test")
            return [0.0, 500.0]  # axis 2 pushed: its last command is not zero

        stats = master.run(controller, 100)
        demand = nodes[1].value(0x6074)
        stop_drives(links)
    assert stats.aborted == "supervision: test" and stats.cycles == 50
    after = bus.sent[start:][bus.sent[start:].index(0x080) :]  # from the first SYNC
    syncs = [i for i, c in enumerate(after) if c == 0x080]
    tripped = after[syncs[50] :]  # the trip cycle's SYNC, then what the trip sent
    first_sdo = tripped.index(0x601)
    assert 0x202 in tripped[1:first_sdo] and 0x080 in tripped[tripped.index(0x202) : first_sdo]
    assert demand == 0


def _enabled_realtime(bus: can.BusABC, rate: float) -> tuple[CiA402Link, CyclicMaster]:
    """Node 1 on ``bus`` connected, configured at ``rate`` [Hz] and enabled (its SYNC watchdog
    at 2000 periods: a loaded host may stall a drive longer than the real-time default), and a
    real-time master of it."""
    port = FramePort(bus)
    link = CiA402Link(port, 1, sync_loss_cycles=2000)
    master = CyclicMaster(port, [link], period=1.0 / rate, mode=Mode.REALTIME)
    link.connect()
    link.configure(1.0 / rate)
    link.enable()
    return link, master


def test_the_quick_stops_first_sync_in_real_time_comes_a_period_after_the_trips() -> None:
    """Real time at 250 Hz (the drive in its own process, as the bench runs it): the quick
    stop's first cycle comes a period after the trip's zero-torque SYNC, however fast the
    quick stop's SDO came back (it went out at once after it, a fraction of a period on)."""
    rate = 250.0
    config = BusConfig.for_trial()
    with drive_process(config), _SentLog(config.open()) as bus:
        link, master = _enabled_realtime(bus, rate)
        start = len(bus.sent)

        def controller(k: int, feedback: object) -> list[float]:
            if k == 5:
                raise TripError("supervision: test")
            return [0.0]

        stats = master.run(controller, 100)
        stop_drives([link])
    assert stats.aborted == "supervision: test"
    syncs = [t for c, t in zip(bus.sent[start:], bus.times[start:], strict=True) if c == 0x080]
    zero, first = syncs[6:8]  # the trip cycle's was syncs[5]; then the zero-torque SYNC
    assert first - zero >= 1.0 / rate  # then on the grid from there (its jitter is the host's)


def test_the_default_velocity_limit_stays_within_what_the_tacho_can_report(
    tmp_path: Path,
) -> None:
    """The HapticMaster's speed is its tacho's (002): 6 V per 1000 rpm into a +-10 V ADC
    (less its 0.05 V offset), through the 10.2 mm lead, clips at 0.282 m/s (the drive's
    offset estimate, disturbed by the clipping, reads up to 0.30 m/s then). A reversal at
    0.35 m/s: the rule (1.25 x 0.35 m/s + 10 h F / m) gives 0.59 m/s, which no reading
    reaches (the run completed, the limit never tripped); the default is 90 % of the tacho's
    range instead, and the run trips on it before the reading clips."""
    text = (
        trial_path("hapticmaster-pd-none")
        .read_text(encoding="utf-8")
        .replace(
            'kind = "reversal"', 'kind = "reversal"\npeak_velocity = 0.35\nacceleration = 2.0', 1
        )
    )
    path = tmp_path / "fast.toml"
    path.write_text(text, encoding="utf-8")
    spec = load_trial(str(path)).with_overrides(duration=0.5)
    trial = prepare_trial(spec, output=tmp_path / "fast.mcap")
    reported = (10.0 - 0.05) / (6.0 / 1000.0 * 60.0 / (2.0 * math.pi)) * 0.0102 / (2.0 * math.pi)
    assert reported == pytest.approx(0.2819, abs=1e-4)
    assert trial.spec.limits["velocity"] == pytest.approx(0.9 * reported, rel=1e-9)
    run = run_direct(trial)
    assert "(limits.velocity)" in run.result.aborted, run.result.aborted
    assert float(np.max(np.abs(run.recording.cycles["velocity"]))) <= reported * 1.001


class _FailingRecv(ForwardingBus):
    """A bus whose receive fails once :attr:`armed` (a CAN interface gone down)."""

    armed = False

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self.armed:
            raise can.CanOperationError("the interface went down")
        return super()._recv_internal(timeout)


def test_an_error_in_the_next_cycles_wait_still_observes_the_cycle_that_ran() -> None:
    """Real time: cycle 39 sent its force, then the bus fails in cycle 40's wait for its
    deadline (before 39 was observed, which happens once 40's SYNC is out): the error reaches
    the caller, and every cycle that sent a force was observed, 39 too (the recording's)."""
    rate = 250.0
    with (
        drive_thread() as (channel, _),
        _FailingRecv(can.Bus(interface="virtual", channel=channel)) as bus,
    ):
        link, master = _enabled_realtime(bus, rate)
        observed: list[int] = []

        def controller(k: int, feedback: object) -> list[float]:
            bus.armed = k == 39
            return [0.0]

        with pytest.raises(can.CanOperationError, match="went down"):
            master.run(controller, 100, observer=lambda r: observed.append(r.index))
        bus.armed = False
        stop_drives([link])
    assert observed == list(range(40))
