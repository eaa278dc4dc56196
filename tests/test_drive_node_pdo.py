"""SYNC cycle, RPDO/TPDO, torque handling, faults and EMCY: golden byte traces."""

from __future__ import annotations

import math

import pytest
from test_drive_node_support import NODE_ID, RATED_TORQUE, Harness, frame, trace

from drive_emulator.axis import AxisFeedback
from protocols.cia402 import PowerState

TPDO1, TPDO2, TPDO3 = 0x180 + NODE_ID, 0x280 + NODE_ID, 0x380 + NODE_ID
RPDO1, RPDO2 = 0x200 + NODE_ID, 0x300 + NODE_ID
EMCY, SDO_TX = 0x80 + NODE_ID, 0x580 + NODE_ID
OK = "00 00 00 00"


@pytest.fixture
def harness() -> Harness:
    return Harness()


def rpdo1(controlword: int, torque: int) -> bytes:
    return controlword.to_bytes(2, "little") + torque.to_bytes(2, "little", signed=True)


def operational_cst(harness: Harness) -> None:
    """NMT operational, mode 10, OPERATION ENABLED through RPDO1."""
    harness.start()
    harness.write(0x6060, 0, 10, 1)
    for controlword in (0x06, 0x07, 0x0F):
        assert harness.send(RPDO1, rpdo1(controlword, 0)) == []


def ok(index: int, subindex: int) -> tuple[int, str]:
    return (SDO_TX, f"60 {index & 0xFF:02x} {index >> 8:02x} {subindex:02x} {OK}")


# -- SYNC and the default PDOs -----------------------------------------------------------------


def test_default_tpdos_on_sync(harness: Harness) -> None:
    harness.start()
    assert harness.sync() == [(TPDO1, "50 02 00 00 00 00"), (TPDO2, "00 00 00 00 00 00")]
    assert harness.axis.periods == [0.001]
    assert harness.axis.torques == [0.0]


def test_cst_cycle_golden_trace(harness: Harness) -> None:
    operational_cst(harness)
    assert harness.node.statusword == 0x1237
    assert harness.send(RPDO1, rpdo1(0x0F, 500)) == []  # 500 per mille = 1 N m
    assert harness.axis.torques == []  # applied at the SYNC, not on reception
    assert harness.sync() == [
        (TPDO1, "37 12 00 00 00 00"),  # statusword 0x1237, position 0 counts
        (TPDO2, "41 00 00 00 f4 01"),  # 65 counts/s (0.1 rad/s), 500 per mille
    ]
    assert harness.axis.torques == [pytest.approx(1.0)]
    assert harness.node.value(0x6074) == 500
    for _ in range(99):
        out = harness.sync()
    # 100 ms at 100 rad/s^2: 10 rad/s, 0.505 rad
    velocity = harness.axis.velocity
    counts = round(harness.axis.angle * 4096 / (2 * math.pi))
    assert velocity == pytest.approx(10.0)
    assert out[0] == (TPDO1, "37 12 " + counts.to_bytes(4, "little").hex(" "))
    assert out[1][1][:11] == round(velocity * 4096 / (2 * math.pi)).to_bytes(4, "little").hex(" ")


def test_sync_with_counter_is_a_sync(harness: Harness) -> None:
    harness.start()
    assert len(harness.send(0x080, [0x01])) == 2


def test_sync_of_wrong_length_is_reported_and_ignored(harness: Harness) -> None:
    harness.start()
    assert harness.send(0x080, [0x01, 0x02]) == [(EMCY, "40 82 11 06 02 00 00 00")]
    assert harness.axis.periods == []


def test_sync_cob_id_is_configurable(harness: Harness) -> None:
    harness.start()
    assert harness.write(0x1005, 0, 0x90, 4) == [ok(0x1005, 0)]
    assert harness.send(0x080) == []
    assert len(harness.send(0x090)) == 2


def test_cycle_period_from_0x1006(harness: Harness) -> None:
    harness.write(0x1006, 0, 250, 4)
    harness.sync()
    assert harness.axis.periods == [pytest.approx(250e-6)]


# -- torque ---------------------------------------------------------------------------------


def test_target_above_max_torque_is_clamped(harness: Harness) -> None:
    operational_cst(harness)
    harness.send(RPDO1, rpdo1(0x0F, 4000))
    out = harness.sync()
    assert harness.axis.torques[-1] == pytest.approx(3000 / 1000 * RATED_TORQUE)
    assert out[0][1].startswith("37 1a")  # bit 11 internal limit active: 0x1A37
    assert harness.node.value(0x6074) == 3000
    assert harness.write(0x6072, 0, 1000, 2) == [ok(0x6072, 0)]
    harness.send(RPDO1, rpdo1(0x0F, -4000))
    harness.sync()
    assert harness.axis.torques[-1] == pytest.approx(-RATED_TORQUE)
    harness.send(RPDO1, rpdo1(0x0F, 999))
    assert harness.sync()[0][1].startswith("37 12")  # no longer limited


@pytest.mark.parametrize(
    ("controlwords", "mode"),
    [
        ((), 10),  # SWITCH ON DISABLED
        ((0x06,), 10),  # READY TO SWITCH ON
        ((0x06, 0x07), 10),  # SWITCHED ON
        ((0x06, 0x07, 0x0F, 0x02), 10),  # QUICK STOP ACTIVE
        ((0x06, 0x07, 0x0F), 0),  # OPERATION ENABLED but no mode
    ],
)
def test_torque_has_no_effect_outside_operation_enabled_cst(
    harness: Harness, controlwords: tuple[int, ...], mode: int
) -> None:
    harness.start()
    harness.write(0x605A, 0, 6, 2)  # stay in QUICK STOP ACTIVE
    harness.write(0x6060, 0, mode, 1)
    for controlword in controlwords:
        harness.send(RPDO1, rpdo1(controlword, 0))
    state = harness.node.power_state
    for _ in range(5):
        harness.send(RPDO1, rpdo1(controlwords[-1] if controlwords else 0x00, 1000))
        out = harness.sync()
        assert out[1][1].endswith("00 00")  # torque actual 0
    assert harness.node.power_state is state
    assert harness.axis.torques == [0.0] * 5
    assert harness.axis.velocity == 0.0
    assert harness.node.value(0x6074) == 0


def test_torque_has_no_effect_in_fault(harness: Harness) -> None:
    operational_cst(harness)
    harness.send(RPDO1, rpdo1(0x0F, 1000))
    harness.sync()
    harness.tick(0.2)  # SYNC loss (100 periods by default) -> fault
    assert harness.axis.command == 0.0  # removed at once: no SYNC to brake with
    for _ in range(3):
        harness.send(RPDO1, rpdo1(0x0F, 1000))
        harness.sync()
    assert harness.node.power_state is PowerState.FAULT
    assert harness.axis.torques[1:] == [0.0, 0.0, 0.0, 0.0]


# -- RPDO -----------------------------------------------------------------------------------


def test_rpdo_of_wrong_length_sends_emcy_and_is_not_processed(harness: Harness) -> None:
    harness.start()
    assert harness.send(RPDO1, [0x06, 0x00, 0x10]) == [(EMCY, "10 82 11 05 01 03 04 00")]
    assert harness.send(RPDO1, [0x06, 0x00, 0x10, 0x00, 0x00]) == [
        (EMCY, "20 82 11 05 01 05 04 00")
    ]
    assert harness.node.power_state is PowerState.SWITCH_ON_DISABLED
    assert harness.node.value(0x6071) == 0
    assert harness.node.value(0x1001) == 0  # transient: not latched


def test_synchronous_rpdo_takes_effect_at_the_next_sync(harness: Harness) -> None:
    assert harness.write(0x1400, 2, 1, 1) == [ok(0x1400, 2)]
    harness.start()
    harness.send(RPDO1, rpdo1(0x06, 0))
    assert harness.node.power_state is PowerState.SWITCH_ON_DISABLED
    harness.send(RPDO1, rpdo1(0x06, 7))  # the latest one wins
    harness.sync()
    assert harness.node.power_state is PowerState.READY_TO_SWITCH_ON
    assert harness.node.value(0x6071) == 7


def test_rpdo_value_refused_by_the_object(harness: Harness) -> None:
    remap(harness, 0x1601, 0x1401, RPDO2, [0x60600008])  # RPDO2: modes of operation
    harness.start()
    assert harness.send(RPDO2, [0x08]) == [(EMCY, "20 63 01 07 60 60 00 00")]  # CSP refused
    assert harness.node.value(0x6060) == 0
    assert harness.send(RPDO2, [0x0A]) == []
    assert harness.node.value(0x6061) == 10


def test_frames_on_disabled_or_foreign_pdo_ids_are_ignored(harness: Harness) -> None:
    harness.start()
    assert harness.send(RPDO2, [0x01]) == []  # RPDO2 not valid
    assert harness.send(0x200 + NODE_ID + 1, rpdo1(0x06, 0)) == []
    assert harness.send(TPDO1, [0] * 6) == []
    assert harness.node.power_state is PowerState.SWITCH_ON_DISABLED


# -- remapping ------------------------------------------------------------------------------


def remap(harness: Harness, mapping: int, communication: int, cob: int, entries: list[int]) -> None:
    """The CiA 301 procedure: invalidate, clear, write entries, set count, validate."""
    assert harness.write(communication, 1, 0x8000_0000 | 0x4000_0000 | cob, 4) == [
        ok(communication, 1)
    ]
    assert harness.write(mapping, 0, 0, 1) == [ok(mapping, 0)]
    for sub, entry in enumerate(entries, start=1):
        assert harness.write(mapping, sub, entry, 4) == [ok(mapping, sub)]
    assert harness.write(mapping, 0, len(entries), 1) == [ok(mapping, 0)]
    assert harness.write(communication, 1, 0x4000_0000 | cob, 4) == [ok(communication, 1)]


def test_compact_8_byte_tpdo_by_sdo_remapping(harness: Harness) -> None:
    remap(harness, 0x1A02, 0x1802, TPDO3, [0x60640020, 0x606C0020])  # position + velocity
    remap(harness, 0x1A00, 0x1800, TPDO1, [0x60410010, 0x60770010, 0x60640020])
    harness.axis.angle = 2 * math.pi * 2  # 8192 counts
    harness.axis.velocity = -2 * math.pi  # -4096 counts/s (and keeps moving: 1 ms step)
    harness.start()
    out = harness.sync()
    counts = round(harness.axis.angle * 4096 / (2 * math.pi))
    position = counts.to_bytes(4, "little").hex(" ")
    assert out == [
        (TPDO1, "50 02 00 00 " + position),
        (TPDO2, "00 f0 ff ff 00 00"),
        (TPDO3, position + " 00 f0 ff ff"),
    ]
    assert counts == 8188


def test_remapped_rpdo_with_mode(harness: Harness) -> None:
    remap(harness, 0x1600, 0x1400, RPDO1, [0x60400010, 0x60710010, 0x60600008])
    harness.start()
    for controlword in (0x06, 0x07, 0x0F):
        harness.send(RPDO1, rpdo1(controlword, 250) + b"\x0a")
    harness.sync()
    assert harness.axis.torques == [pytest.approx(0.5)]


@pytest.mark.parametrize(
    ("index", "subindex", "value", "size", "code"),
    [
        (0x1600, 1, 0x60400010, 4, "22 00 00 08"),  # RPDO1 valid: mapping locked
        (0x1600, 0, 0, 1, "22 00 00 08"),
        (0x1400, 1, 0x0000_0206, 4, "30 00 09 06"),  # CAN-ID change while valid
        (0x1400, 1, 0x2000_0205, 4, "30 00 09 06"),  # 29-bit
        (0x1400, 2, 252, 1, "30 00 09 06"),  # RTR-only type
        (0x1800, 2, 241, 1, "30 00 09 06"),  # reserved type
        (0x1401, 1, 0x0000_0605, 4, "30 00 09 06"),  # restricted CAN-ID (SDO rx)
        (0x1401, 1, 0x0000_0705, 4, "30 00 09 06"),  # restricted CAN-ID (heartbeat)
        (0x1014, 0, 0x0000_0086, 4, "30 00 09 06"),  # EMCY CAN-ID change while valid
        (0x1600, 9, 0, 4, "11 00 09 06"),  # only 8 entries
    ],
)
def test_pdo_parameter_aborts(
    harness: Harness, index: int, subindex: int, value: int, size: int, code: str
) -> None:
    mux = f"{index & 0xFF:02x} {index >> 8:02x} {subindex:02x}"
    assert harness.write(index, subindex, value, size) == [(SDO_TX, f"80 {mux} {code}")]


@pytest.mark.parametrize(
    ("mapping", "entry"),
    [
        (0x1601, 0x60410010),  # statusword is read-only: not in an RPDO
        (0x1601, 0x60400008),  # wrong length for the controlword
        (0x1601, 0x12340010),  # no such object
        (0x1601, 0x10000020),  # device type is not mappable
        (0x1A02, 0x60760020),  # rated torque is not mappable
    ],
)
def test_objects_that_cannot_be_mapped(harness: Harness, mapping: int, entry: int) -> None:
    mux = f"{mapping & 0xFF:02x} {mapping >> 8:02x} 01"
    assert harness.write(mapping, 1, entry, 4) == [(SDO_TX, f"80 {mux} 41 00 04 06")]


def test_mapping_entries_locked_until_count_is_zero_and_length_limit(harness: Harness) -> None:
    harness.write(0x1800, 1, 0xC000_0185, 4)  # TPDO1 not valid
    assert harness.write(0x1A00, 3, 0x606C0020, 4) == [(SDO_TX, "80 00 1a 03 22 00 00 08")]
    harness.write(0x1A00, 0, 0, 1)
    for sub, entry in enumerate((0x60640020, 0x606C0020, 0x60410010), start=1):
        harness.write(0x1A00, sub, entry, 4)
    assert harness.write(0x1A00, 0, 3, 1) == [(SDO_TX, "80 00 1a 00 42 00 04 06")]  # 80 bits
    assert harness.write(0x1A00, 0, 2, 1) == [ok(0x1A00, 0)]


# -- event-driven and remote TPDOs ----------------------------------------------------------


def test_event_driven_tpdo_on_change_and_event_timer(harness: Harness) -> None:
    remap(harness, 0x1A02, 0x1802, TPDO3, [0x60410010])
    assert harness.write(0x1802, 2, 255, 1) == [ok(0x1802, 2)]
    assert harness.write(0x1802, 5, 20, 2) == [ok(0x1802, 5)]  # every 20 ms at least
    assert harness.start() == [(TPDO3, "50 02")]
    assert harness.write(0x6040, 0, 0x06, 2) == [ok(0x6040, 0), (TPDO3, "31 02")]
    assert harness.tick(0.019) == []
    assert harness.tick(0.001) == [(TPDO3, "31 02")]
    assert harness.sync() == [(TPDO1, "31 02 00 00 00 00"), (TPDO2, "00 00 00 00 00 00")]


def test_remote_request_answered_only_when_allowed(harness: Harness) -> None:
    harness.start()
    harness.sync()
    assert trace(harness.node.handle(frame(TPDO1, remote=True))) == []  # bit 30 set
    assert harness.write(0x1800, 1, 0x0000_0185, 4) == [ok(0x1800, 1)]  # allow RTR
    assert trace(harness.node.handle(frame(TPDO1, remote=True))) == [(TPDO1, "50 02 00 00 00 00")]


# -- faults ---------------------------------------------------------------------------------


def test_software_position_limit_faults_and_allows_recovery(harness: Harness) -> None:
    """Accelerating at 200 rad/s^2 towards 0x607D:2 = 100 counts, the drive faults when its
    braking distance at the quick-stop deceleration (150 rad/s^2) reaches the limit, brakes
    the axis to rest at the limit and only then reports FAULT; reset and enabled there, it
    runs back in."""
    assert harness.write(0x607D, 2, 100, 4) == [ok(0x607D, 2)]
    operational_cst(harness)
    harness.send(RPDO1, rpdo1(0x0F, 1000))  # 2 N m: 200 rad/s^2
    for _ in range(60):
        out = harness.sync()
        if harness.node.power_state is not PowerState.OPERATION_ENABLED:
            break
    position = harness.node.value(0x6064)
    # x + v^2 / 2a = 100 counts with v^2 = 2 * 200 rad/s^2 * x: at 43 counts, less the margin
    assert isinstance(position, int) and 35 <= position <= 43  # before the limit
    emcy = (EMCY, "12 86 21 03 " + position.to_bytes(4, "little").hex(" "))
    assert out[0] == emcy  # 0x8612, generic + profile, above max, position
    assert out[1][1].startswith("1f 02")  # TPDO1: FAULT REACTION ACTIVE
    assert harness.node.value(0x603F) == 0x8612
    assert harness.node.value(0x1001) == 0x21
    highest = 0
    for _ in range(60):
        out = harness.sync()
        highest = max(highest, harness.node.value(0x6064))  # type: ignore[type-var]
        if harness.axis.velocity > 0.3:
            assert harness.axis.command < 0.0  # braking while it moves out
        if harness.node.power_state is PowerState.FAULT:
            break
    assert harness.node.power_state is PowerState.FAULT  # once at rest
    assert 85 <= highest <= 101  # stopped at the limit (4096 counts/rev: 1.5 mrad per count)
    assert abs(harness.axis.velocity) < 0.3  # the standstill deadband 0x606F
    reset = harness.send(RPDO1, rpdo1(0x80, 0))
    assert reset == [(EMCY, "00 00 00 00 00 00 00 00")]
    for controlword in (0x06, 0x07, 0x0F):
        harness.send(RPDO1, rpdo1(controlword, -1000))
    for _ in range(5):
        harness.sync()
    assert harness.node.power_state is PowerState.OPERATION_ENABLED
    assert harness.axis.velocity < 0.0


def test_below_min_limit(harness: Harness) -> None:
    harness.write(0x607D, 1, -50, 4)
    operational_cst(harness)
    harness.send(RPDO1, rpdo1(0x0F, -1000))
    emcies = []
    for _ in range(50):
        emcies += [data for cob, data in harness.sync() if cob == EMCY]
    assert len(emcies) == 1 and emcies[0].startswith("12 86 21 04")


def test_sync_loss_watchdog_threshold() -> None:
    h = Harness(sync_loss_cycles=3)
    operational_cst(h)
    h.sync()
    assert h.tick(0.0034) == []
    assert h.node.power_state is PowerState.OPERATION_ENABLED
    assert h.tick(0.0002) == [(EMCY, "00 81 11 01 03 00 00 00")]  # 3.6 periods
    assert h.node.power_state is PowerState.FAULT_REACTION_ACTIVE
    assert h.tick() == []
    assert h.node.power_state is PowerState.FAULT


def test_sync_loss_watchdog_guards_operation_enabled_only(harness: Harness) -> None:
    operational_cst(harness)
    assert [cob for cob, _ in harness.tick(1.0)] == [EMCY]  # enabled, and no SYNC came
    harness.tick()  # fault reaction complete
    assert harness.node.power_state is PowerState.FAULT
    harness.send(RPDO1, rpdo1(0x80, 0))  # fault reset
    harness.send(RPDO1, rpdo1(0x06, 0))
    harness.send(RPDO1, rpdo1(0x07, 0))  # SWITCHED ON
    assert harness.node.power_state is PowerState.SWITCHED_ON
    harness.sync()
    assert harness.tick(1.0) == []  # SYNC stopped, but no torque to protect
    assert harness.send(RPDO1, rpdo1(0x0F, 0)) == []
    assert harness.tick() == []  # enabling restarts the watchdog ...
    assert [cob for cob, _ in harness.tick(1.0)] == [EMCY]  # ... and no SYNC after it faults


def test_sync_loss_watchdog_off_with_zero() -> None:
    h = Harness(sync_loss_cycles=0)
    operational_cst(h)
    h.sync()
    assert h.tick(10.0) == []
    assert h.node.power_state is PowerState.OPERATION_ENABLED


def test_non_finite_feedback_faults(harness: Harness) -> None:
    operational_cst(harness)
    harness.axis.feedback = lambda: AxisFeedback(0, math.nan, 0.0)  # type: ignore[method-assign]
    out = harness.sync()
    assert out[0] == (EMCY, "00 73 81 02 00 00 00 00")
    assert harness.node.power_state is PowerState.FAULT_REACTION_ACTIVE


def test_emcy_can_be_disabled(harness: Harness) -> None:
    assert harness.write(0x1014, 0, 0x8000_0085, 4) == [ok(0x1014, 0)]
    operational_cst(harness)
    harness.sync()
    assert harness.tick(1.0) == []
    assert harness.node.power_state is PowerState.FAULT_REACTION_ACTIVE


def test_sync_watchdog_restarts_on_every_enable() -> None:
    """A SYNC seen long before the drive is enabled again must not trip the watchdog at once:
    enabling restarts it; no SYNC within the limit after that faults."""
    h = Harness(sync_loss_cycles=3)
    operational_cst(h)
    h.sync()
    h.send(RPDO1, rpdo1(0x07, 0))  # back to SWITCHED ON: torque off
    assert h.tick(1.0) == []
    h.send(RPDO1, rpdo1(0x0F, 0))  # enable again, a second after the last SYNC
    assert h.tick() == []
    assert h.node.power_state is PowerState.OPERATION_ENABLED
    h.sync()
    assert h.tick(2 * h.node.cycle_period) == []
    assert [cob for cob, _ in h.tick(2 * h.node.cycle_period)] == [EMCY]


def test_a_buffered_synchronous_rpdo_changes_nothing_until_the_sync(harness: Harness) -> None:
    """The node skips its statusword/TPDO refresh after a frame that changed nothing: a
    synchronous RPDO waits for the SYNC, and only then does the event-driven TPDO report
    the new state (here: controlword 0x06, SWITCH ON DISABLED -> READY TO SWITCH ON)."""
    remap(harness, 0x1A02, 0x1802, TPDO3, [0x60410010])
    assert harness.write(0x1802, 2, 255, 1) == [ok(0x1802, 2)]  # on change only
    assert harness.write(0x1400, 2, 1, 1) == [ok(0x1400, 2)]  # RPDO1 synchronous
    assert harness.start() == [(TPDO3, "50 02")]  # NMT start alone sends the statusword
    assert harness.send(RPDO1, rpdo1(0x06, 0)) == []  # buffered: no change yet
    assert harness.node.value(0x6041) == 0x0250
    out = harness.sync()
    assert (TPDO3, "31 02") in out and harness.node.value(0x6041) == 0x0231
