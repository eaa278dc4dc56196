"""The emulated drive stops its axis as a careful CiA 402 drive does: quick stop 0x605A and
fault reaction 0x605E brake along the ramps 0x6084/0x6085 to a standstill judged with a
deadband and end in the state the profile prescribes; software position limits 0x607D stop
the axis at the limit and let it be driven back; 0x6072 is bounded by the amplifier.

On the HapticMaster preset's real axis (friction, compliance, a noisy tacho with an offset),
stepped by SYNC frames with a manual clock. Reference numbers: the quick-stop deceleration is a
quarter, the slow-down a twentieth of what the peak torque gives the axis inertia."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from test_drive_node_support import NODE_ID, Harness, PlantHarness, RigidInertia

from drive_emulator.direct_drive import DirectDrive
from protocols.cia402 import PowerState

EMCY = 0x80 + NODE_ID
SOD, QSA, QSA_STOPPED, FRA, FAULT = 0x0250, 0x0217, 0x0617, 0x021F, 0x0218
PUSH = 3000  # per mille: 0.41 N m, about 17 m/s^2 at the nut on the HapticMaster
WINDOW = 0.010  # [s] the standstill window 0x6070 by default


def nut_deceleration(h: PlantHarness, index: int) -> float:
    """A deceleration object as [m/s^2] at the nut."""
    raw = h.node.value(index)
    assert isinstance(raw, int)
    return h.to_nut(h.node.scaling.counts_to_angular_acceleration(raw))


def run_to(h: PlantHarness, speed: float, torque: int = PUSH) -> None:
    """Push until the load moves at ``speed`` [m/s]."""
    for _ in range(1000):
        if h.velocity() >= speed:
            return
        h.cycle(0x0F, torque)
    raise AssertionError(f"never reached {speed} m/s")


@pytest.mark.parametrize(
    ("option", "ramp", "end"),
    [(1, 0x6084, SOD), (2, 0x6085, SOD), (5, 0x6084, QSA_STOPPED), (6, 0x6085, QSA_STOPPED)],
)
def test_quick_stop_brakes_along_its_ramp_and_ends_as_cia_402_says(
    option: int, ramp: int, end: int
) -> None:
    """From 0.3 m/s, the master still asking for 3000 per mille: the drive brakes along the
    ramp (friction helps: never longer, never further than the ramp alone), its torque bounded
    by 0x6072, and ends in SWITCH ON DISABLED (1, 2) or holding in QUICK STOP ACTIVE (5, 6).
    Today's drive coasted in 0x0217 and never completed."""
    h = PlantHarness()
    assert h.write(0x605A, 0, option, 2)[0][1].startswith("60")
    run_to(h, 0.3)
    v0, x0 = h.velocity(), h.position()
    a = nut_deceleration(h, ramp)
    limit = h.node.value(0x6072)
    assert isinstance(limit, int)
    cycles = 0
    while h.node.statusword != end:
        h.cycle(0x02, PUSH)  # quick stop, the stale target still in the RPDO
        demand = h.node.value(0x6074)
        assert isinstance(demand, int) and abs(demand) <= limit
        cycles += 1
        assert cycles * h.period < v0 / a + WINDOW + 0.02, f"still 0x{h.node.statusword:04X}"
    distance = h.position() - x0
    assert 0.0 < distance < v0**2 / (2 * a) + 0.3e-3
    assert abs(h.axis.truth().motor_velocity) < 5e-3  # m/s (the load may swing on its coupling)
    rest = h.position()
    for _ in range(100):  # 40 ms more
        h.cycle(0x02, PUSH)
    assert h.node.statusword == end
    assert abs(h.position() - rest) < 0.2e-3
    if end == SOD:
        assert h.axis.truth().commanded_torque == 0.0


def test_each_quick_stop_option_takes_its_own_time() -> None:
    """From 0.3 m/s: option 0 removes the torque at once (SWITCH ON DISABLED in the same
    cycle), option 2 (0x6085) brakes in a few tens of milliseconds, option 1 (0x6084, five
    times gentler) takes longer, though friction (about 2 m/s^2 here) shortens it."""
    cycles = {}
    for option in (0, 1, 2):
        h = PlantHarness()
        h.write(0x605A, 0, option, 2)
        run_to(h, 0.3)
        count = 1
        h.cycle(0x02, PUSH)
        while h.node.statusword != SOD:
            h.cycle(0x02, PUSH)
            count += 1
        cycles[option] = count
        if option == 0:
            assert h.axis.truth().commanded_torque == 0.0
    assert cycles[0] == 1
    assert cycles[1] > 2 * cycles[2] > 2 * 25  # 25 cycles: the 10 ms standstill window


@pytest.mark.parametrize("reaction", [1, 2, 3])
def test_a_fault_reaction_brakes_and_reports_fault_once_at_rest(reaction: int) -> None:
    """A lost RPDO deadline (0x6007 = 1: fault) at 0.3 m/s with 0x605E = 1/2/3 (slow-down ramp,
    quick-stop ramp, torque limit): FAULT REACTION ACTIVE while the drive brakes, FAULT once the
    axis stands; today's drive removed the torque and reported FAULT at once."""
    h = PlantHarness()
    h.write(0x605E, 0, reaction, 2)
    h.write(0x1400, 5, 5, 2)  # RPDO1 deadline 5 ms
    run_to(h, 0.3)
    v0 = h.velocity()
    statuses = []
    for _ in range(1000):
        h.cycle(None)  # the master is gone, SYNC goes on
        statuses.append(h.node.statusword)
        if h.node.statusword == FAULT:
            break
    assert statuses[-1] == FAULT
    braking = statuses.count(FRA)
    peak = h.to_nut(h.axis.max_torque / h.axis.inertia)
    a = {1: nut_deceleration(h, 0x6084), 2: nut_deceleration(h, 0x6085), 3: peak}[reaction]
    assert braking * h.period >= WINDOW  # at least the standstill window
    assert braking * h.period < v0 / a + WINDOW + 0.04
    rest = h.position()
    for _ in range(100):  # torque off in FAULT: the axis stays where it was braked to rest
        h.cycle(None)
    assert abs(h.position() - rest) < 0.3e-3  # (the compliant load springs back a little)
    assert h.node.value(0x603F) == 0x8250


def test_fault_reaction_0_coasts_and_faults_at_once() -> None:
    h = PlantHarness()
    h.write(0x605E, 0, 0, 2)
    h.write(0x1400, 5, 5, 2)
    run_to(h, 0.3)
    seen = []
    for _ in range(20):
        h.cycle(None)
        seen.append(h.node.statusword)
    assert FAULT in seen
    assert h.axis.truth().commanded_torque == 0.0


def test_the_position_limit_stops_the_axis_at_the_limit_from_0_3_m_per_s() -> None:
    """Pushing on towards 0x607D:2, 15 mm ahead, at 0.3 m/s: the drive faults on its braking
    distance and its reaction stops the axis at the limit. Today's drive removed the torque
    beyond the limit and the axis coasted 27.9 mm past it."""
    h = PlantHarness()
    limit = h.position() + 0.015
    h.write(0x607D, 2, h.counts(limit), 4)
    highest, fastest, faulted = h.position(), 0.0, 0
    for _ in range(2000):
        h.cycle(0x0F, PUSH)  # the master insists
        highest, fastest = max(highest, h.position()), max(fastest, h.velocity())
        faulted += h.node.statusword == FAULT
        if faulted > 250:  # 0.1 s in FAULT: time for any coasting
            break
    assert h.node.statusword == FAULT
    assert h.node.value(0x603F) == 0x8612
    assert fastest > 0.3
    assert limit - 2e-3 < highest <= limit + 0.05e-3  # at the limit, never past it


def test_at_standstill_beyond_a_limit_the_drive_enables_and_runs_back_in() -> None:
    """The axis stands 1 mm beyond 0x607D:2 (the limit moved under it): with the noisy tacho
    the drive stays enabled for 0.2 s at zero torque, takes an inward command, and faults again
    only when pushed further out. Today's drive faulted at once (``velocity > 0.0``)."""
    h = PlantHarness()
    for _ in range(50):
        h.cycle(0x0F, 0)
    outside = h.position() - 1e-3
    h.write(0x607D, 2, h.counts(outside), 4)
    for _ in range(500):
        h.cycle(0x0F, 0)
        assert h.node.power_state is PowerState.OPERATION_ENABLED
    start = h.position()
    for _ in range(250):  # 0.1 s inwards
        h.cycle(0x0F, -PUSH)
        assert h.node.power_state is PowerState.OPERATION_ENABLED
    assert h.position() < start - 5e-3
    for _ in range(500):  # and out again, through the limit: stopped there
        h.cycle(0x0F, PUSH)
        if h.node.power_state is not PowerState.OPERATION_ENABLED:
            break
    assert h.node.value(0x603F) == 0x8612
    assert h.position() < outside + 0.05e-3


def test_max_torque_is_bounded_by_the_amplifier_peak() -> None:
    """0x6072 takes the peak (6 N m = 3000 per mille here) and less; above it the SDO aborts
    with 0x06090031 (value too high). Today's drive accepted 65535."""
    h = Harness()
    assert h.write(0x6072, 0, 65535, 2) == [(0x585, "80 72 60 00 31 00 09 06")]
    assert h.write(0x6072, 0, 3001, 2) == [(0x585, "80 72 60 00 31 00 09 06")]
    assert h.write(0x6072, 0, 3000, 2) == [(0x585, "60 72 60 00 00 00 00 00")]
    assert h.write(0x6072, 0, 1000, 2) == [(0x585, "60 72 60 00 00 00 00 00")]
    assert h.node.value(0x6072) == 1000


def test_the_eds_describes_every_stopping_and_supervision_object() -> None:
    """What a master reads from the EDS (canopen's parser): the objects of these behaviours,
    their types, access, defaults and ranges as CiA 301/402 define them. The drive overwrites
    0x6084, 0x6085 and 0x606F from its motor when it starts."""
    from protocols.od import load_canopen

    parsed = load_canopen(NODE_ID)
    expected = {  # (index, sub): (data type, access, default, low, high)
        (0x6007, 0): (0x0003, "rw", 1, 0, 3),  # abort connection option code
        (0x605A, 0): (0x0003, "rw", 2, 0, 8),  # quick stop option code
        (0x605E, 0): (0x0003, "rw", 2, 0, 4),  # fault reaction option code
        (0x606F, 0): (0x0006, "rw", 100, None, None),  # velocity threshold [counts/s]
        (0x6070, 0): (0x0006, "rw", 10, None, None),  # velocity threshold time [ms]
        (0x6084, 0): (0x0007, "rw", 1_000_000, 1, None),  # profile deceleration
        (0x6085, 0): (0x0007, "rw", 1_000_000, 1, None),  # quick stop deceleration
        (0x1016, 1): (0x0007, "rw", 0, None, None),  # consumer heartbeat time 1
        (0x1400, 5): (0x0006, "rw", 0, None, None),  # RPDO1 event timer (deadline) [ms]
        (0x1403, 5): (0x0006, "rw", 0, None, None),
        (0x2000, 0): (0x0006, "rw", 100, 0, 65535),  # SYNC-loss limit [periods]
    }
    for (index, sub), (data_type, access, default, low, high) in expected.items():
        var = (
            parsed[index]
            if sub == 0 and index not in (0x1016, 0x1400, 0x1403)
            else parsed[index][sub]
        )
        assert (var.data_type, var.access_type, var.default) == (data_type, access, default), var
        assert (var.min, var.max) == (low, high), var
    assert parsed[0x1016][0].default == 1 and parsed[0x1400][0].default == 5
    h = Harness()  # and the drive sets its motor's values
    assert h.node.value(0x6085) == round(0.25 * 600.0 * 4096 / (2 * math.pi))
    assert h.node.value(0x6084) == round(0.05 * 600.0 * 4096 / (2 * math.pi))
    assert h.node.value(0x606F) == round(0.3 * 4096 / (2 * math.pi))


@pytest.mark.parametrize("eds", [None, "protocols/drives/fixed-map-drive.eds"])
def test_a_deceleration_of_zero_is_refused_and_the_quick_stop_still_brakes(
    eds: str | None,
) -> None:
    """0x6084/0x6085 = 0 abort with 0x06090032 (value too low) on either drive, whatever its
    EDS says: the drive application needs a ramp that ends. The second drive's EDS had no low
    limit; it took 0 and the quick stop that followed raised out of the node (ValueError)."""
    h = Harness(eds=None if eds is None else Path(eds))
    for index in (0x6084, 0x6085):
        code = f"80 {index & 0xFF:02x} 60 00 32 00 09 06"
        assert h.write(index, 0, 0, 4) == [(0x585, code)]
    h.start()
    h.enable_cst()
    assert h.write(0x6071, 0, 1000, 2)[0][1].startswith("60")
    for _ in range(20):  # 2 N m for 20 ms: 4 rad/s
        h.sync()
        h.tick(0.001)
    h.write(0x6040, 0, 0x02, 2)
    for _ in range(60):  # 0x6085 by default: 150 rad/s^2 (the second drive's: more)
        h.sync()
        h.tick(0.001)
    assert h.node.power_state is PowerState.SWITCH_ON_DISABLED
    assert abs(h.axis.velocity) < 0.3


def test_the_braking_distance_counts_on_no_more_than_the_max_torque_gives() -> None:
    """0x6072 lowered to 300 per mille (0.6 N m: 60 rad/s^2 on the 0.01 kg m^2 rotor) under a
    quick-stop ramp 0x6085 of 150 rad/s^2, the rotor pushed at that limit towards 0x607D:2 at
    3 rad: the drive faults early enough to brake at 0.6 N m and stands before the limit. It
    reckoned with the ramp's 150 rad/s^2 and the rotor ran 1.2 rad past."""
    h = Harness()
    assert h.write(0x6072, 0, 300, 2)[0][1].startswith("60")
    limit = 3.0  # [rad]
    h.write(0x607D, 2, round(limit * 4096 / (2 * math.pi)), 4)
    h.start()
    h.write(0x6060, 0, 10, 1)
    rpdo1 = 0x200 + NODE_ID
    for controlword in (0x06, 0x0F):
        h.send(rpdo1, controlword.to_bytes(2, "little") + (300).to_bytes(2, "little"))
    for _ in range(1000):  # about 0.45 s to the fault and its reaction's end
        h.send(rpdo1, (0x0F).to_bytes(2, "little") + (300).to_bytes(2, "little"))
        h.sync()
        h.tick(0.001)
        if h.node.power_state is PowerState.FAULT:
            break
    assert h.node.power_state is PowerState.FAULT
    assert h.node.value(0x603F) == 0x8612
    assert limit - 0.1 < h.axis.angle <= limit  # braked at 0.6 N m from 13 rad/s


def test_the_direct_drive_disables_out_of_a_quick_stop_that_holds() -> None:
    """The direct engine's drive as the bus master's: 0x605A = 6, braked to rest and holding
    in QUICK STOP ACTIVE (0x0617); disable takes it to READY TO SWITCH ON with no torque.
    It stayed holding (shutdown is no transition from QUICK STOP ACTIVE). A drive still braking
    there (0x0217) is left to brake."""
    axis = RigidInertia()
    drive = DirectDrive(NODE_ID, axis)
    drive.write(0x605A, 0, 6)
    drive.write(0x6060, 0, 10)
    drive.enable()
    for _ in range(20):
        drive.sync(1000)
    drive.quick_stop()
    drive.sync(1000)
    drive.disable()
    assert drive.statusword == QSA
    drive.sync(1000)
    assert axis.command < -1.0  # braking on: 150 rad/s^2 on 0.01 kg m^2
    for _ in range(100):
        drive.sync(1000)
    assert drive.statusword == QSA_STOPPED
    drive.disable()
    assert drive.power_state is PowerState.READY_TO_SWITCH_ON
    drive.sync(1000)
    assert axis.command == 0.0
