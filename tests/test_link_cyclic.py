"""The cyclic master and the CiA 402 link under stress: lost frames, garbage on the bus, the SYNC
watchdog, quick stop, real-time pacing, two drives on one bus, the bus-load check."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable

import can
import pytest

from hil.bus import BusConfig, socketcan_available
from hil.bus.load import BusLoadWarning
from hil.bus.wrappers import ForwardingBus
from hil.link.cia402 import CiA402Link
from hil.link.cyclic import CyclicMaster, Mode, stop_drives
from hil.link.pdo_plan import COMPACT, STANDARD, check_plans
from hil.link.port import FramePort
from kernel.errors import ConfigError
from protocols.cia402 import PowerState
from protocols.error_codes import EmcyCode
from protocols.od import Index
from tests.bench_support import drive_process, drive_thread, pd_trial

PERIOD = 1.0 / 2500
N_PER_N_M = 2 * math.pi / 0.0102
"""[N/(N m)] force at the HapticMaster's nut per motor torque (10.2 mm lead)."""


class DroppingBus(ForwardingBus):
    """Loses every n-th received frame with a given CAN-ID (a frame lost on the wire)."""

    def __init__(self, inner: can.BusABC, can_id: int, every: int) -> None:
        super().__init__(inner)
        self.can_id, self.every, self.seen, self.dropped = can_id, every, 0, 0

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        msg, filtered = super()._recv_internal(timeout)
        if msg is not None and msg.arbitration_id == self.can_id:
            self.seen += 1
            if self.seen % self.every == 0:
                self.dropped += 1
                return None, filtered
        return msg, filtered


def _virtual(channel: str) -> can.BusABC:
    return can.Bus(interface="virtual", channel=channel, receive_own_messages=False)


def _enabled_link(port: FramePort, node_id: int = 1, **options: object) -> CiA402Link:
    return _set_up(CiA402Link(port, node_id, **options))  # type: ignore[arg-type]


def _set_up(link: CiA402Link, period: float = PERIOD) -> CiA402Link:
    """Connect, configure and enable ``link``."""
    link.connect()
    link.configure(period)
    link.enable()
    return link


def _lockstep_watchdog(master: CyclicMaster, links: list[CiA402Link]) -> None:
    """The SYNC-loss limit the trial runner sets in lockstep (2 s at the default feedback
    timeout): a stall long enough to trip it would already cost feedback, which these tests
    count, so the watchdog is never what a loaded host trips first."""
    for link in links:
        link.sync_loss_cycles = master.watchdog_cycles()


def test_a_lost_frame_costs_one_cycle_and_is_counted() -> None:
    with drive_thread() as (channel, _), DroppingBus(_virtual(channel), 0x181, 25) as bus:
        port = FramePort(bus)
        # the lockstep timeout (0.2 s, far beyond what a loaded host delays a frame), so that
        # only the dropped frames count as lost; waiting that long is no SYNC loss (1 s)
        link = _enabled_link(port, sync_loss_cycles=2500)
        master = CyclicMaster(port, [link], period=PERIOD)
        start = time.monotonic()
        stats = master.run(lambda k, fb: [0.0], 200)
        elapsed = time.monotonic() - start
        stop_drives([link])
    assert stats.cycles == 200
    assert bus.dropped == 8
    assert stats.lost_feedback == bus.dropped
    assert elapsed < 10.0  # each loss costs one 0.2 s timeout, never a hang


def test_garbage_on_the_bus_neither_crashes_nor_stalls_the_link() -> None:
    with drive_thread() as (channel, nodes), _virtual(channel) as bus, _virtual(channel) as rogue:
        port = FramePort(bus)
        # Drive, master and sprayer share one GIL here: a scheduling stall of 8 ms (the default
        # 20-period SYNC watchdog) is not what this test is about.
        link = _enabled_link(port, sync_loss_cycles=1000)
        stop = threading.Event()

        def spray() -> None:
            junk = [
                (0x181, b"\x01\x02\x03"),  # TPDO1 of our drive, wrong length
                (0x281, bytes(3)),  # TPDO2, wrong length
                (0x081, b"\xff"),  # EMCY, too short
                (0x701, b"\x99"),  # heartbeat, unknown state
                (0x581, b"\x00"),  # SDO answer nobody asked for, too short
                (0x123, b"junk"),  # nobody's id
                (0x185, bytes(6)),  # TPDO of a node that does not exist
            ]
            k = 0
            while not stop.is_set() and k < 20000:
                can_id, data = junk[k % len(junk)]
                rogue.send(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))
                k += 1
                if k % 50 == 0:
                    time.sleep(0.001)

        sprayer = threading.Thread(target=spray, name="rogue")
        sprayer.start()
        try:
            master = CyclicMaster(port, [link], period=PERIOD, feedback_timeout=0.1)
            stats = master.run(lambda k, fb: [0.01 * N_PER_N_M * math.sin(k / 100)], 1000)
        finally:
            stop.set()
            sprayer.join()
        stop_drives([link])
        assert stats.cycles == 1000
        # the drive kept running: it stayed enabled until we disabled it
        assert nodes[0].power_state is PowerState.READY_TO_SWITCH_ON
        assert stats.lost_feedback < 50


FAULT_TIMEOUT = 2.0
"""[s] the wait for a drive's fault once its watchdog is armed (it trips milliseconds later; a
loaded host delays the drive thread, never the fault)."""
STATE_POLL = 0.001  # [s] how often _until looks at the drive thread's state


def _until(port: FramePort, condition: Callable[[], bool], timeout: float) -> bool:
    """Wait for ``condition`` on the drive thread's state, which no frame announces, taking
    frames meanwhile: True once it holds, False after ``timeout`` [s]."""
    deadline = time.monotonic() + timeout
    while not port.wait_for(condition, STATE_POLL):
        if time.monotonic() > deadline:
            return False
    return True


def _arm_sync_watchdog(link: CiA402Link, cycles: int) -> None:
    """Set the drive's SYNC-loss limit 0x2000 by SDO, the drive enabled and the cycles over.

    Lockstep cycles have no wall-clock period, and a loaded host stalls either thread for
    milliseconds at any time: a limit of a few periods trips during set-up or the cycles. So
    the tests that need it tight run their cycles with the watchdog off (0x2000 = 0) and arm
    it once the master has fallen silent, which trips it whatever the load."""
    link.sdo.write(Index.SYNC_LOSS_LIMIT, 0, cycles)


def test_enabling_a_drive_still_in_its_fault_reaction_waits_for_fault_before_the_reset() -> None:
    """NMT stop with 0x6007 = 1 faults the drive; without SYNC its braking reaction lasts
    0x2000 = 1000 periods (0.4 s). The link enables it meanwhile: it waits for FAULT, then
    resets. Before, its fault reset came in FAULT REACTION ACTIVE, where CiA 402 takes none,
    and the drive stayed in FAULT (the bus test of the stalled drive failed so, now and then)."""
    with drive_thread() as (channel, nodes), _virtual(channel) as bus:
        port = FramePort(bus)
        link = _enabled_link(port, sync_loss_cycles=0)
        link.sdo.write(Index.SYNC_LOSS_LIMIT, 0, 1000)  # the silent reaction's length
        link.sdo.write(0x6007, 0, 1)
        port.send(0x000, bytes((0x02, 1)))  # NMT stop
        assert _until(port, lambda: nodes[0].power_state is not PowerState.OPERATION_ENABLED, 1.0)
        assert nodes[0].power_state is PowerState.FAULT_REACTION_ACTIVE
        link.enable()
        assert nodes[0].power_state is PowerState.OPERATION_ENABLED
        assert link.emergencies[-1].error_code == 0  # the fault reset's "error reset" EMCY
        stop_drives([link])


def test_sync_watchdog_removes_torque_when_the_master_stops() -> None:
    with drive_thread() as (channel, nodes), _virtual(channel) as bus:
        port = FramePort(bus)
        link = _enabled_link(port, sync_loss_cycles=0)
        master = CyclicMaster(port, [link], period=PERIOD)
        stats = master.run(lambda k, fb: [0.05 * N_PER_N_M], 50)  # a force that moves the axis
        assert stats.aborted == "" and stats.cycles == 50
        node = nodes[0]
        assert node.value(0x6077) != 0
        _arm_sync_watchdog(link, 25)  # the master has stopped: 10 ms later the drive trips
        assert port.wait_for(lambda: bool(link.emergencies), FAULT_TIMEOUT)
        assert [e.error_code for e in link.emergencies] == [EmcyCode.COMMUNICATION]
        assert _until(port, lambda: node.power_state is PowerState.FAULT, FAULT_TIMEOUT)
        assert node.power_state is PowerState.FAULT
        # SYNC resumes: the drive advances its plant again, but with no torque
        master.run(lambda k, fb: [0.05 * N_PER_N_M], 5)
        assert node.value(0x6077) == 0
        assert node.value(0x6074) == 0


def test_quick_stop_takes_the_torque_from_the_master_and_brakes() -> None:
    with drive_thread() as (channel, nodes), _virtual(channel) as bus:
        port = FramePort(bus)
        link = CiA402Link(port, 1)
        master = CyclicMaster(port, [link], period=PERIOD)
        _lockstep_watchdog(master, [link])  # not 40 ms: a loaded host stalls that long
        _set_up(link)
        master.run(lambda k, fb: [0.1 * N_PER_N_M], 20)
        link.quick_stop()
        master.run(lambda k, fb: [0.1 * N_PER_N_M], 5)
        node = nodes[0]
        # from the first cycle on the drive's own stop decides, not the master's 0.1 N m
        assert node.value(0x6074) != node.value(0x6071)
        # at standstill (inside the deadband 0x606F for 0x6070) the quick stop completes:
        # option code 0x605A = 2 ends in SWITCH ON DISABLED
        assert node.value(0x605A) == 2
        master.run(lambda k, fb: [0.1 * N_PER_N_M], 100)
        assert node.power_state is PowerState.SWITCH_ON_DISABLED


def test_disable_leaves_a_quick_stop_that_holds() -> None:
    """0x605A = 6 (quick-stop ramp, then hold in QUICK STOP ACTIVE): once the drive holds
    (0x0617), the link's disable takes it out (disable voltage, then shutdown: READY TO SWITCH
    ON, no torque). Shutdown alone is no transition from QUICK STOP ACTIVE: the drive went on
    holding after the master had left."""
    with drive_thread() as (channel, nodes), _virtual(channel) as bus:
        port = FramePort(bus)
        link = CiA402Link(port, 1)
        master = CyclicMaster(port, [link], period=PERIOD)
        _lockstep_watchdog(master, [link])
        _set_up(link)
        link.sdo.write(0x605A, 0, 6)
        master.run(lambda k, fb: [0.1 * N_PER_N_M], 20)
        link.quick_stop()
        master.run(lambda k, fb: [0.0], 100)
        node = nodes[0]
        assert node.statusword & 0x046F == 0x0407  # holding, target reached
        link.disable()
        assert node.power_state is PowerState.READY_TO_SWITCH_ON
        port.send(0x080, b"")  # one more cycle: no torque demanded
        deadline = time.monotonic() + 2.0
        while node.value(0x6074) != 0 and time.monotonic() < deadline:
            time.sleep(0.001)
        assert node.value(0x6074) == 0


def test_realtime_mode_paces_sync_on_the_wall_clock() -> None:
    """What holds however loaded the host is: every SYNC's deadline lies on the period's grid,
    one period after the last, or as many as were lost after a missed one (never a burst to
    catch up, never a period skipped for nothing); SYNC never goes out before its deadline;
    the cycles take at least their periods of wall time; the PD loop still follows its sine.
    (Whether the deadlines are met is the host's business: bench/bench_link.py measures it.)
    The master's clock reads as on a host up for 11.6 days: deadlines summed period by period
    onto such a clock drift off the grid (by 1e-6 of a period within 300 cycles at 9 hours)."""
    # across two processes, as the bench runs: a drive thread in this process would share the
    # GIL with the master's busy wait, which real time does not tolerate
    rate, cycles = 1000.0, 1000
    config = BusConfig.for_trial()

    def clock() -> float:
        return time.perf_counter() + 1.0e6

    with drive_process(config), config.open() as bus:
        # the SYNC watchdog (tested on its own above) at 2 s: a loaded host may stall the drive
        # process longer than the real-time default of 20 periods, which trips it, rightly
        samples, stats, link = pd_trial(
            bus, cycles, rate=rate, mode=Mode.REALTIME, sync_loss_cycles=2000,
            max_silent_cycles=cycles,  # a loaded host may delay feedback: no abort for that
            clock=clock,
        )  # fmt: skip
        assert link.emergencies == []
        assert stats.aborted == ""
        assert max(s.position for s in samples) > 0.003  # the 5 mm, 1 Hz sine
        assert link.power_state() is PowerState.READY_TO_SWITCH_ON  # disabled at the end
    assert stats.cycles == cycles
    assert len(stats.jitter) == len(stats.slack) == cycles
    assert min(stats.jitter) >= 0.0  # no SYNC before its deadline
    assert stats.wall_time >= (cycles - 1) / rate  # never faster than the wall clock
    assert stats.real_time_factor <= cycles / (cycles - 1)
    assert stats.missed_deadlines == sum(s < 0.0 for s in stats.slack)
    period = 1.0 / rate
    grid = [(s.sync_time - j) / period for s, j in zip(samples, stats.jitter, strict=True)]
    assert all(abs(n - round(n)) < 1e-6 for n in grid) and round(grid[0]) == 0
    for k in range(cycles - 1):
        slack = samples[k].slack
        step = 1 if slack >= 0.0 else math.floor(-slack / period) + 1
        assert round(grid[k + 1]) - round(grid[k]) == step, k


def test_two_drives_on_one_bus_with_the_compact_mapping() -> None:
    rate = 2000.0
    with pytest.warns(BusLoadWarning):
        load = check_plans([COMPACT, COMPACT], rate, 1_000_000)
    assert 0.8 < load.load_worst <= 1.0
    with drive_thread("xy-stage") as (channel, nodes), _virtual(channel) as bus:
        port = FramePort(bus)
        links = [CiA402Link(port, n, plan=COMPACT) for n in (1, 2)]
        master = CyclicMaster(port, links, period=1.0 / rate)
        # not the link's 50 ms: drive 1 is enabled while drive 2 is set up (55 SDOs)
        _lockstep_watchdog(master, links)
        for link in links:
            _set_up(link, 1.0 / rate)
        refs = (0.002, -0.001)  # m: each axis to its own set point
        kp, kd = 1.0e8, 7.0e5  # N/m, N s/m: about 30 Hz on the 2470 kg (reflected) rotor

        def controller(k: int, feedback: object) -> list[float]:
            out = []
            for link, fb, ref in zip(links, feedback, refs, strict=True):  # type: ignore[call-overload]
                assert link.info is not None
                force = kp * (ref - fb.position) - kd * fb.velocity
                out.append(force)
            return out

        stats = master.run(controller, 2000)
        positions = [link.feedback().position for link in links]
        stop_drives(links)
    assert stats.lost_feedback == 0
    assert [n.node_id for n in nodes] == [1, 2]
    for position, ref in zip(positions, refs, strict=True):
        assert position == pytest.approx(ref, abs=30e-6)  # rolling friction 1273 N / kp = 13 um


def test_bus_load_refuses_what_does_not_fit_and_says_what_would() -> None:
    with pytest.warns(BusLoadWarning, match="100.00%"):
        load = check_plans([STANDARD], 2500, 1_000_000)  # 400 bit: exactly 100 %, allowed
    assert load.bits_worst == 400 and load.bits_nominal == 332
    with pytest.raises(ConfigError, match=r"at most 1342 Hz at 1000000 bit/s"):
        check_plans([STANDARD, STANDARD], 2000, 1_000_000)


def test_socketcan_link_where_vcan0_exists() -> None:
    usable, reason = socketcan_available("vcan0")
    if not usable:
        pytest.skip(reason)
    from drive_emulator import host

    with can.Bus(interface="socketcan", channel="vcan0") as drive_bus:
        _, axes = host.load("hapticmaster-z", 1, 0)
        nodes = host.make_nodes(axes)
        stop = threading.Event()
        thread = threading.Thread(target=host.serve, args=(drive_bus, nodes, stop))
        thread.start()
        try:
            with can.Bus(interface="socketcan", channel="vcan0") as bus:
                samples, stats, _ = pd_trial(bus, 500)
        finally:
            stop.set()
            thread.join()
    assert stats.lost_feedback == 0 and len(samples) == 500


class DelayingBus(ForwardingBus):
    """Holds back the n-th received frame with a given CAN-ID for ``delay`` seconds: a frame
    that arrives after its cycle gave up on it."""

    def __init__(self, inner: can.BusABC, can_id: int, nth: int, delay: float) -> None:
        super().__init__(inner)
        self.can_id, self.nth, self.delay, self.seen = can_id, nth, delay, 0
        self.held: tuple[float, can.Message] | None = None

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if self.held is not None and time.monotonic() >= self.held[0]:
            msg, self.held = self.held[1], None
            return msg, False
        msg, filtered = super()._recv_internal(timeout)
        if msg is not None and msg.arbitration_id == self.can_id:
            self.seen += 1
            if self.seen == self.nth:
                self.held = (time.monotonic() + self.delay, msg)
                return None, filtered
        return msg, filtered


LATE_FRAME_TIMEOUT = 0.2
"""[s] the feedback timeout of the late-frame test (the late frame comes after twice that)."""


def _open_loop_positions(bus: can.BusABC, cycles: int) -> tuple[list[float], int]:
    """Feedback positions under a torque sequence that ignores the feedback."""
    port = FramePort(bus)
    # one TPDO a cycle (compact); a feedback timeout far beyond what a loaded host delays a
    # frame, and a SYNC watchdog (1 s) beyond that: the wait for a late frame is no SYNC loss
    link = _enabled_link(port, plan=COMPACT, sync_loss_cycles=2500)
    master = CyclicMaster(port, [link], period=PERIOD, feedback_timeout=LATE_FRAME_TIMEOUT)
    positions: list[float] = []
    stats = master.run(
        lambda k, fb: [0.2 * N_PER_N_M * math.sin(k / 40)],
        cycles,
        observer=lambda r: positions.append(r.feedback[0].position),
    )
    stop_drives([link])
    return positions, stats.lost_feedback


def test_a_late_frame_does_not_delay_the_feedback_from_then_on() -> None:
    with drive_thread(seed=2) as (channel, _), _virtual(channel) as bus:
        reference, lost = _open_loop_positions(bus, 400)
    assert lost == 0
    with (
        drive_thread(seed=2) as (channel, _),
        DelayingBus(_virtual(channel), 0x181, 100, 2 * LATE_FRAME_TIMEOUT) as bus,
    ):
        disturbed, lost = _open_loop_positions(bus, 400)
    assert lost == 1
    # the late frame costs its own cycle (stale) and, when it finally comes, at most the cycle
    # whose wait takes it and the next one (whose own answer it displaced); every other cycle
    # sees its own feedback, and none is left one cycle behind from then on. (When it comes
    # depends on the threads' timing: in a drain before a SYNC it costs nothing; in a wait,
    # e.g. woken by a heartbeat, it costs those two cycles.)
    wrong = [k for k, (a, b) in enumerate(zip(disturbed, reference, strict=True)) if a != b]
    assert wrong[0] == 99
    assert len(wrong) <= 3
    if len(wrong) > 1:
        assert wrong[-1] - wrong[1] <= 1  # the two cycles around the late frame, adjacent
    assert disturbed[-100:] == reference[-100:]


def test_the_cycles_stop_when_the_drive_faults_or_falls_silent() -> None:
    with drive_thread() as (channel, _), _virtual(channel) as bus:
        port = FramePort(bus)
        link = _enabled_link(port, sync_loss_cycles=0)
        master = CyclicMaster(port, [link], period=PERIOD, feedback_timeout=0.01)
        stats = master.run(lambda k, fb: [0.0], 10)
        assert stats.aborted == "" and stats.cycles == 10
        _arm_sync_watchdog(link, 5)  # the master falls silent: 5 periods later the drive trips
        assert port.wait_for(lambda: bool(link.emergencies), FAULT_TIMEOUT)
        stats = master.run(lambda k, fb: [0.0], 100)
        assert stats.cycles == 0
        assert "drive faulted (statusword 0x0218" in stats.aborted
        assert "EMCY 0x8100" in stats.aborted
    with drive_thread() as (channel, _), DroppingBus(_virtual(channel), 0x181, 1) as bus:
        port = FramePort(bus)
        link = _enabled_link(port, sync_loss_cycles=1000)
        master = CyclicMaster(port, [link], period=PERIOD, feedback_timeout=0.005)
        assert master.max_silent_cycles == 25  # lockstep: 25 timeouts (>= 0.1 s)
        stats = master.run(lambda k, fb: [0.0], 100)
        assert stats.cycles == 24
        assert stats.aborted == "node 1: no feedback for 25 cycles in a row"
    # in real time a silent cycle is one period: 0.1 s of them at 2500 Hz
    assert CyclicMaster(port, [link], period=PERIOD, mode=Mode.REALTIME).max_silent_cycles == 250


def test_idle_work_runs_while_waiting_and_never_delays_a_waiting_frame() -> None:
    """FramePort's idle hook: done when no frame is waiting, never instead of one."""
    channel = f"idle-{threading.get_ident()}-{time.monotonic_ns()}"
    with _virtual(channel) as ours, _virtual(channel) as theirs:
        pieces: list[int] = []
        got: list[can.Message] = []

        def work() -> bool:
            pieces.append(len(got))
            if len(pieces) == 50:  # after 50 pieces of work, the frame we wait for arrives
                theirs.send(can.Message(arbitration_id=0x181, data=b"\x01", is_extended_id=False))
            return len(pieces) < 1000

        port = FramePort(ours, idle=work)
        port.subscribe(0x181, got.append)
        assert port.wait_for(lambda: bool(got), timeout=2.0)
        assert len(pieces) == 50  # the frame sent in piece 50 was taken before a 51st piece
        assert pieces == [0] * 50  # and no piece ran once the frame was there
        # with nothing left to do, the wait sleeps in the bus until its timeout: no busy loop
        calls: list[float] = []

        def nothing() -> bool:
            calls.append(time.monotonic())
            return False

        port.idle = nothing
        start = time.monotonic()
        assert not port.wait_for(lambda: False, timeout=0.05)
        assert time.monotonic() - start >= 0.05
        assert 1 <= len(calls) <= 3
