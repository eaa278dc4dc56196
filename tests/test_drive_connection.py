"""The emulated drive when its master goes away: the abort connection option 0x6007 on NMT
state changes and lost heartbeats, the heartbeat consumer 0x1016 (EMCY 0x8130), RPDO deadline
monitoring by the RPDO event timer 0x1400:5 (EMCY 0x8250), and the SYNC watchdog 0x2000
counting wall time from the last SYNC's arrival, not from when a queued SYNC is processed.

DriveNode calls with a manual clock: a rigid rotor (2 N m rated, 6 N m peak, 0.01 kg m^2) for
the state logic, the HapticMaster preset's real axis for the issue's dead-master case."""

from __future__ import annotations

import pytest
from test_drive_node_support import NODE_ID, Harness, PlantHarness, frame, trace

from protocols.cia402 import PowerState

EMCY, RPDO1, HEARTBEAT_OF_MASTER = 0x80 + NODE_ID, 0x200 + NODE_ID, 0x701
S = PowerState


def rpdo1(controlword: int, torque: int) -> bytes:
    return controlword.to_bytes(2, "little") + torque.to_bytes(2, "little", signed=True)


def spinning(option: int) -> Harness:
    """NMT operational, CST enabled by RPDO1, 0x6007 = ``option``, 2 N m for 50 ms: 10 rad/s."""
    h = Harness()
    assert h.write(0x6007, 0, option, 2) == [(0x585, "60 07 60 00 00 00 00 00")]
    h.start()
    h.write(0x6060, 0, 10, 1)
    for controlword in (0x06, 0x07, 0x0F):
        h.send(RPDO1, rpdo1(controlword, 1000))
    for _ in range(50):
        h.send(RPDO1, rpdo1(0x0F, 1000))
        h.sync()
        h.tick(0.001)
    assert h.axis.velocity == pytest.approx(10.0, rel=0.05)
    return h


def synced(h: Harness, cycles: int) -> list[PowerState]:
    """``cycles`` SYNCs (the SYNC producer lives on), a millisecond apart; the states."""
    states = []
    for _ in range(cycles):
        h.sync()
        h.tick(0.001)
        states.append(h.node.power_state)
    return states


@pytest.mark.parametrize("command", [0x02, 0x80, 0x82])  # stop, pre-operational, reset comm.
def test_leaving_operational_with_option_1_faults_and_brakes_to_rest(command: int) -> None:
    """0x6007 = 1: NMT stop / pre-operational / reset communication in OPERATION ENABLED
    faults the drive (0x8100, manufacturer byte 0x0A); its reaction brakes the rotor to rest,
    then FAULT. Today's drive kept applying the last 2 N m."""
    h = spinning(1)
    h.send(0x000, [command, NODE_ID])
    assert h.node.power_state is S.FAULT_REACTION_ACTIVE
    assert h.node.value(0x603F) == 0x8100
    states = synced(h, 200)
    assert S.FAULT in states
    assert abs(h.axis.velocity) < 0.3
    braking = h.axis.torques[-200:]
    assert braking[0] == pytest.approx(-1.5, abs=0.3)  # J a: 0.01 kg m^2 at 150 rad/s^2
    assert max(braking) < 0.1  # never driving on (a little the other way: the loop's lag)


def test_leaving_operational_with_option_2_disables_voltage() -> None:
    h = spinning(2)
    h.send(0x000, [0x80, NODE_ID])
    assert h.node.power_state is S.SWITCH_ON_DISABLED
    assert h.axis.command == 0.0  # torque off at once
    synced(h, 10)
    assert h.axis.torques[-10:] == [0.0] * 10


def test_leaving_operational_with_option_3_quick_stops() -> None:
    """0x6007 = 3: a quick stop with 0x605A = 2, ramp 0x6085 (150 rad/s^2): 10 rad/s take 67 ms;
    standing once the rotor moved less than the deadband within the 10 ms window 0x6070 (which
    the ramp's slow end may fill), then SWITCH ON DISABLED."""
    h = spinning(3)
    h.send(0x000, [0x02, NODE_ID])
    assert h.node.power_state is S.QUICK_STOP_ACTIVE
    states = synced(h, 120)
    assert 67 <= states.index(S.SWITCH_ON_DISABLED) <= 67 + 10 + 2
    assert abs(h.axis.velocity) < 0.3


def test_the_heartbeat_consumer_reports_a_lost_master_and_acts_on_0x6007() -> None:
    """0x1016:1 = node 1, 50 ms. Monitoring starts with the first heartbeat; once one is 50 ms
    overdue: EMCY 0x8130 (manufacturer byte 0x08, node 1, 50 ms) and, with 0x6007 = 1, the
    fault reaction. Today's drive had no 0x1016 (SDO abort 0x06020000)."""
    h = spinning(1)
    assert h.write(0x1016, 1, (1 << 16) | 50, 4) == [(0x585, "60 16 10 01 00 00 00 00")]
    assert synced(h, 100)[-1] is S.OPERATION_ENABLED  # no heartbeat yet: not monitored
    lost = []
    for k in range(200):
        if k < 60 and k % 10 == 0:
            h.send(HEARTBEAT_OF_MASTER, [0x05])  # the master, operational, every 10 ms
        lost += [data for cob, data in h.sync() + h.tick(0.001) if cob == EMCY]
        if lost:
            break
    assert lost == ["30 81 11 08 01 32 00 00"]
    assert k == pytest.approx(50 + 50, abs=2)  # the last heartbeat at 50 ms, 50 ms allowed
    assert h.node.power_state is S.FAULT_REACTION_ACTIVE
    assert h.node.value(0x603F) == 0x8130
    assert S.FAULT in synced(h, 400)  # 40 rad/s by then, braked at 150 rad/s^2


def test_a_lost_heartbeat_with_option_0_is_only_reported() -> None:
    h = spinning(0)
    h.write(0x1016, 1, (1 << 16) | 20, 4)
    h.send(HEARTBEAT_OF_MASTER, [0x05])
    emcy = [data for _ in range(40) for cob, data in h.sync() + h.tick(0.001) if cob == EMCY]
    assert emcy == ["30 81 11 08 01 14 00 00"]
    assert h.node.power_state is S.OPERATION_ENABLED


def test_a_dead_master_with_sync_still_arriving_does_not_drive_the_axis_on() -> None:
    """The issue's case on the HapticMaster: SYNC alone is no loss before the first RPDO1 (CiA
    301); then 700 per mille in every RPDO1, then the master's
    cyclic command stops while SYNC goes on for 0.5 s. RPDO1's deadline 0x1400:5 = 10 ms
    drops the target torque, sends EMCY 0x8250 (manufacturer byte 0x09, RPDO 1, 10 ms) and,
    with 0x6007 = 1, faults: the axis is braked to rest within a few millimetres. Today's drive
    kept the 700 per mille and the axis ran 56.6 mm."""
    h = PlantHarness()
    assert h.write(0x1400, 5, 10, 2)[0][1].startswith("60 00 14 05")
    for _ in range(100):  # CiA 301: the deadline is watched from the first reception on
        assert all(cob != EMCY for cob, _ in h.cycle(None))
    for _ in range(250):  # 0.1 s of commands
        h.cycle(0x0F, 700)
    start, emcy = h.position(), []
    for k in range(1250):  # 0.5 s of SYNC alone
        emcy += [(k, data) for cob, data in h.cycle(None) if cob == EMCY]
    assert [data for _, data in emcy] == ["50 82 11 09 01 0a 00 00"]
    assert emcy[0][0] * h.period == pytest.approx(0.010, abs=2 * h.period)
    assert h.node.power_state is S.FAULT
    assert h.node.value(0x603F) == 0x8250
    assert h.node.value(0x6071) == 0
    assert 0.0 < h.position() - start < 5e-3


def test_an_emulated_drive_late_to_its_own_sync_does_not_blame_its_master() -> None:
    """RPDO1's deadline 10 ms, a master in lockstep (its next RPDO1 answers the drive's TPDO).
    The drive process is descheduled for 30 ms just after RPDO1 and SYNC arrived: it handles
    them 30 ms late (their arrival kept), answers, ticks, and the master's next RPDO1 comes a
    millisecond after that answer. No RPDO was late: no EMCY, still enabled. Before, the SYNC
    counted the deadline to its handling (EMCY 0x8250 on a loaded host's test run), and a tick
    right after the late answer blamed the master for waiting on it. A master that goes
    silent behind such a late answer (SYNC going on) is still found out within 10 ms of it."""
    h = PlantHarness()
    h.write(0x1400, 5, 10, 2)
    for _ in range(100):
        h.cycle(0x0F, 100)
    h.clock.advance(0.030)
    late = h.node.handle(frame(RPDO1, rpdo1(0x0F, 100)), age=0.030)
    late += h.node.handle(frame(0x080), age=0.0299)
    late += h.node.tick()
    assert EMCY not in [cob for cob, _ in trace(late)]
    h.clock.advance(0.001)
    for _ in range(100):
        assert all(cob != EMCY for cob, _ in h.cycle(0x0F, 100))
    assert h.node.power_state is S.OPERATION_ENABLED
    h.clock.advance(0.030)  # descheduled again, and the master died meanwhile
    h.node.handle(frame(RPDO1, rpdo1(0x0F, 100)), age=0.030)
    h.node.handle(frame(0x080), age=0.0299)
    assert EMCY not in [cob for cob, _ in trace(h.node.tick())]
    emcy = [(k, data) for k in range(40) for cob, data in h.cycle(None) if cob == EMCY]
    assert [data for _, data in emcy] == ["50 82 11 09 01 0a 00 00"]
    assert emcy[0][0] * h.period <= 0.010


def _lockstep(h: PlantHarness) -> None:
    """RPDO1's deadline 10 ms (the SYNC watchdog off), then 50 lockstep cycles."""
    h.write(0x1400, 5, 10, 2)
    h.write(0x2000, 0, 0, 2)
    for _ in range(50):
        h.cycle(0x0F, 100)


def _late_answer(h: PlantHarness, rpdo_age: float, sync_age: float) -> list[tuple[int, str]]:
    """:func:`_lockstep`, then RPDO1 and SYNC handled 30 ms late, with the ages given [s]; what
    the drive sent then."""
    _lockstep(h)
    h.clock.advance(0.030)
    out = h.node.handle(frame(RPDO1, rpdo1(0x0F, 100)), age=rpdo_age)
    return trace(out + h.node.handle(frame(0x080), age=sync_age))


def _first_rpdo_loss(h: PlantHarness, step: float = 0.0005) -> float:
    """Ticks ``step`` [s] apart, nothing received: the time [s] to the EMCY 0x8250."""
    for k in range(1, 200):
        h.clock.advance(step)
        emcy = [data for cob, data in trace(h.node.tick()) if cob == EMCY]
        if emcy:
            assert emcy == ["50 82 11 09 01 0a 00 00"]
            return k * step
    raise AssertionError("no EMCY 0x8250")


def test_a_drive_descheduled_while_it_works_on_a_sync_does_not_blame_its_master() -> None:
    """The SYNC handled at once, but the plant step takes 30 ms (descheduled in it): the TPDOs
    leave 30 ms after the SYNC came and the lockstep master's RPDO1 a millisecond later. The
    deadline allows for the answer's delay to when the TPDOs were made; before, to when the
    SYNC's handling began (EMCY 0x8250 at the tick after it)."""
    h = PlantHarness()
    _lockstep(h)
    advance = h.axis.advance

    def descheduled(period: float) -> None:
        h.clock.advance(0.030)
        advance(period)

    h.axis.advance = descheduled  # type: ignore[method-assign]
    out = h.node.handle(frame(RPDO1, rpdo1(0x0F, 100))) + h.node.handle(frame(0x080))
    h.axis.advance = advance  # type: ignore[method-assign]
    assert EMCY not in [cob for cob, _ in trace(out + h.node.tick())]
    h.clock.advance(0.001)
    assert all(cob != EMCY for cob, _ in h.cycle(0x0F, 100))


def test_a_master_silent_behind_a_late_answer_gets_the_answers_delay_and_no_more() -> None:
    """The answer 30 ms late, then nothing (no RPDO, no SYNC): the EMCY comes the deadline after
    the answer (RPDO and SYNC arrived together), not later. Had the master's RPDO1 answered
    that SYNC, the deadline counts from it: the drive's lateness is no excuse for it."""
    h = PlantHarness()
    assert EMCY not in [cob for cob, _ in _late_answer(h, rpdo_age=0.030, sync_age=0.030)]
    assert _first_rpdo_loss(h) == pytest.approx(0.010, abs=0.001)
    h = PlantHarness()
    _late_answer(h, rpdo_age=0.030, sync_age=0.030)
    h.clock.advance(0.001)
    h.node.handle(frame(RPDO1, rpdo1(0x0F, 100)))  # the master's answer, its last frame
    assert _first_rpdo_loss(h) == pytest.approx(0.010, abs=0.001)


def test_an_rpdo_read_before_its_sync_counts_as_before_it_whatever_its_stamp() -> None:
    """Arrival stamps need not rise in the order frames are read (the kernel's, converted to
    the node's clock): RPDO1 read before the SYNC but stamped 0.1 ms after it still gets the
    late answer's allowance."""
    h = PlantHarness()
    assert EMCY not in [cob for cob, _ in _late_answer(h, rpdo_age=0.0299, sync_age=0.030)]
    assert EMCY not in [cob for cob, _ in trace(h.node.tick())]
    assert _first_rpdo_loss(h) == pytest.approx(0.010, abs=0.001)


def test_the_queued_syncs_of_a_dead_real_time_master_are_judged_by_their_arrivals() -> None:
    """A real-time master's RPDO1 stops, its SYNC goes on every millisecond; the drive stalls
    from 5 ms to 40 ms after the last RPDO1, then handles the queued SYNCs: the EMCY comes at
    the one that arrived just after the 10 ms deadline (each queued SYNC's predecessor was
    answered after it arrived: no allowance), not cycles of stale torque later."""
    h = PlantHarness()
    _lockstep(h)
    h.node.handle(frame(RPDO1, rpdo1(0x0F, 100)))
    last_rpdo = h.clock()
    for _ in range(5):
        h.node.handle(frame(0x080))
        h.clock.advance(0.001)
        h.node.tick()
    h.clock.advance(0.035)
    for j in range(5, 41):
        age = h.clock() - (last_rpdo + j * 0.001)
        if EMCY in [cob for cob, _ in trace(h.node.handle(frame(0x080), age=age))]:
            break
    assert j in (10, 11)  # 10 ms to the SYNC that came at 10 ms, rounded either way


def test_the_sync_watchdog_counts_from_the_arrival_of_queued_syncs() -> None:
    """The master sent SYNC every millisecond and stopped; the drive was busy and handles the
    last 20 of them 150 ms after the first of those arrived. The watchdog (100 periods) counts
    from their arrival: the fault is due at once, not 100 ms after the queue is drained (today's
    drive: the 32-114 ms late fault of the issue)."""
    h = Harness()
    h.enable_cst()
    h.start()
    synced(h, 50)
    h.clock.advance(0.150)
    for i in range(20):  # arrived at 0, 1, ..., 19 ms into those 150 ms
        h.node.handle(frame(0x080), age=0.150 - 0.001 * i)
    assert h.node.power_state is S.OPERATION_ENABLED  # each arrived 1 ms after the last
    assert [cob for cob, _ in trace(h.node.tick())] == [EMCY]  # 131 ms since the last arrival
    assert h.node.value(0x603F) == 0x8100


def test_the_default_sync_watchdog_rides_out_a_20_ms_stall_of_the_master() -> None:
    """A master on a loaded 2-core host misses its SYNC by tens of milliseconds now and then
    (bench/sync_gaps.py measures it); the default limit 0x2000 = 100 periods (100 ms at the
    default 1 ms) rides it out. Today's default of 3 periods faulted after 3.5 ms."""
    h = Harness()
    h.enable_cst()
    h.start()
    synced(h, 10)
    h.clock.advance(0.020)
    assert h.node.tick() == []
    synced(h, 10)
    assert h.node.power_state is S.OPERATION_ENABLED


@pytest.mark.parametrize("command", [0x02, 0x82])  # stop, reset communication
def test_nmt_stop_or_a_reset_from_pre_operational_acts_on_0x6007(command: int) -> None:
    """Enabled by SDO in PRE-OPERATIONAL (target torque 0x6071 by SDO too), 0x6007 = 1: NMT
    stop (CiA 402: "NMT stopped state entered") or reset communication faults the drive and it
    brakes; a stopped node takes no SDO, so its master could not have changed the torque. The
    drive kept applying 2 N m (only leaving OPERATIONAL counted)."""
    h = Harness()
    h.enable_cst()
    assert h.write(0x6071, 0, 1000, 2)[0][1].startswith("60")
    synced(h, 20)
    h.send(0x000, [command, NODE_ID])
    assert h.node.power_state is S.FAULT_REACTION_ACTIVE
    assert h.node.value(0x603F) == 0x8100
    assert S.FAULT in synced(h, 60)
    assert abs(h.axis.velocity) < 0.3


def test_heartbeat_monitoring_goes_on_across_the_nmt_start() -> None:
    """0x1016:1 = node 1, 50 ms: the master's heartbeat heard in PRE-OPERATIONAL, then its NMT
    start, then nothing more from it (its RPDO1 keeps coming, as from a cyclic thread left
    running): EMCY 0x8130 and the fault 50 ms after that heartbeat. The drive forgot the
    heartbeat on the NMT state change and never noticed the master was gone."""
    h = Harness()
    h.write(0x1016, 1, (1 << 16) | 50, 4)
    h.send(HEARTBEAT_OF_MASTER, [0x7F])
    h.start()
    h.write(0x6060, 0, 10, 1)
    for controlword in (0x06, 0x0F):
        h.send(RPDO1, rpdo1(controlword, 0))
    lost: list[str] = []
    cycles = 0
    while not lost and cycles < 100:
        h.send(RPDO1, rpdo1(0x0F, 500))
        lost += [data for cob, data in h.sync() + h.tick(0.001) if cob == EMCY]
        cycles += 1
    assert lost == ["30 81 11 08 01 32 00 00"]
    assert cycles == pytest.approx(50, abs=2)
    assert h.node.power_state is S.FAULT_REACTION_ACTIVE


def test_a_reset_communication_neither_ends_the_braking_nor_the_sync_watchdog() -> None:
    """0x6007 = 1 and NMT reset communication at 10 rad/s, the drive process ticking before
    the next SYNC (as host.serve may): the fault reaction brakes to rest. The reset forgot the
    last SYNC's time, the tick took that for a silent SYNC and removed the torque (the rotor
    coasted on at 10 rad/s). With 0x6007 = 0 the drive stays enabled and its SYNC watchdog
    still counts from the last SYNC: it faults when no SYNC follows (it never did)."""
    h = spinning(1)
    h.send(0x000, [0x82, NODE_ID])
    h.tick(0.0005)
    assert S.FAULT in synced(h, 200)
    assert abs(h.axis.velocity) < 0.3
    h = spinning(0)
    h.send(0x000, [0x82, NODE_ID])
    assert h.node.power_state is S.OPERATION_ENABLED
    h.tick(0.2)  # 200 periods without SYNC, the limit 0x2000 being 100: torque off
    h.tick(0.001)
    assert h.node.power_state is S.FAULT
    assert h.node.value(0x603F) == 0x8100
