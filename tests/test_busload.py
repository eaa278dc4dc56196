"""Bus-load accounting checked against frames built bit by bit, and the wire-time bus."""

from __future__ import annotations

import itertools
import threading
import time
import uuid
import warnings
from collections.abc import Iterator

import can
import can.interfaces.virtual
import pytest

from hil.bus.load import (
    BusLoad,
    BusLoadWarning,
    FrameSpec,
    LoadLevel,
    check_bus_load,
    cycle_load,
    frame_bits,
    frame_time,
)
from hil.bus.wrappers import WireTimeBus
from kernel.errors import ConfigError

# -- leak check ------------------------------------------------------------------------------


@pytest.fixture(autouse=True)
def no_leaks() -> Iterator[None]:
    """Fail a test that leaves a thread running or a virtual channel open."""
    before = set(threading.enumerate())
    yield
    deadline = time.monotonic() + 1.0
    while (extra := set(threading.enumerate()) - before) and time.monotonic() < deadline:
        time.sleep(0.01)
    assert not extra, f"threads left running: {extra}"
    assert not can.interfaces.virtual.channels, "virtual channels left open"


# -- an independent model of the CAN 2.0 data frame --------------------------------------------

# (field, width in bits, subject to stuffing), Bosch CAN 2.0 A and B; data goes after DLC.
BASE_FIELDS = [("SOF", 1), ("ID", 11), ("RTR", 1), ("IDE", 1), ("r0", 1), ("DLC", 4)]
EXTENDED_FIELDS = [
    ("SOF", 1),
    ("ID-A", 11),
    ("SRR", 1),
    ("IDE", 1),
    ("ID-B", 18),
    ("RTR", 1),
    ("r1", 1),
    ("r0", 1),
    ("DLC", 4),
]
CRC_BITS = 15
TAIL_FIELDS = [("CRC delimiter", 1), ("ACK slot", 1), ("ACK delimiter", 1), ("EOF", 7), ("IFS", 3)]


def stuff(bits: list[int]) -> list[int]:
    """Insert a complementary bit after every five equal transmitted bits (stuff bits count)."""
    out: list[int] = []
    run = 0
    for bit in bits:
        run = run + 1 if out and out[-1] == bit else 1
        out.append(bit)
        if run == 5:
            out.append(1 - bit)
            run = 1
    return out


def max_stuff_bits(length: int) -> int:
    """Most stuff bits any sequence of ``length`` bits can need: a DP over the current run."""
    # best[r]: most stuff bits so far over sequences whose transmitted stream ends in a run of r
    best = {0: 0}
    for _ in range(length):
        nxt: dict[int, int] = {}
        for run, count in best.items():
            # the next bit either continues the run or starts a new one
            for new_run in {run + 1, 1}:
                stuffed = count + (new_run == 5)
                key = 1 if new_run == 5 else new_run  # the stuff bit starts a run of one
                nxt[key] = max(nxt.get(key, -1), stuffed)
        best = nxt
    return max(best.values())


def stuffed_length(dlc: int, extended: bool) -> int:
    fields = EXTENDED_FIELDS if extended else BASE_FIELDS
    return sum(width for _, width in fields) + 8 * dlc + CRC_BITS


def tail_length() -> int:
    return sum(width for _, width in TAIL_FIELDS)


def to_bits(value: int, width: int) -> list[int]:
    return [(value >> i) & 1 for i in range(width - 1, -1, -1)]


def crc15(bits: list[int]) -> list[int]:
    """CAN CRC-15 (x^15 + x^14 + x^10 + x^8 + x^7 + x^4 + x^3 + 1) of ``bits``, MSB first."""
    crc = 0
    for bit in bits:
        feedback = bit ^ ((crc >> 14) & 1)
        crc = (crc << 1) & 0x7FFF
        if feedback:
            crc ^= 0x4599
    return to_bits(crc, 15)


def base_frame_bits(can_id: int, data: bytes) -> tuple[list[int], list[int]]:
    """Return (stuffed part before stuffing, unstuffed tail) of a real base data frame."""
    head = [0, *to_bits(can_id, 11), 0, 0, 0, *to_bits(len(data), 4)]
    for byte in data:
        head += to_bits(byte, 8)
    head += crc15(head)
    tail = [1] + [0, 1] + [1] * 7 + [1] * 3  # ACK slot driven dominant by a receiver
    return head, tail


def test_stuffing_routine_matches_the_rule() -> None:
    assert stuff([0] * 5) == [0] * 5 + [1]
    assert stuff([0] * 4) == [0] * 4
    # the stuff bit starts the next run: 5 zeros, stuff 1, then four ones make a run of five
    assert stuff([0] * 5 + [1] * 4) == [0] * 5 + [1] + [1] * 4 + [0]


def test_dp_maximum_agrees_with_exhaustive_search() -> None:
    for length in range(1, 15):
        exhaustive = max(
            len(stuff(list(bits))) - length for bits in itertools.product((0, 1), repeat=length)
        )
        assert max_stuff_bits(length) == exhaustive, length


@pytest.mark.parametrize("extended", [False, True])
@pytest.mark.parametrize("dlc", range(9))
def test_frame_bits_against_bit_level_model(dlc: int, extended: bool) -> None:
    length = stuffed_length(dlc, extended)
    # five equal bits, then runs of four that each continue the run begun by a stuff bit
    worst_pattern = [0] * 5 + [b for k in range(length) for b in [(k + 1) % 2] * 4]
    worst_pattern = worst_pattern[:length]
    attained = len(stuff(worst_pattern)) - length
    assert attained == max_stuff_bits(length)  # the bound is reached by some bit pattern
    assert frame_bits(dlc, extended) == length + max_stuff_bits(length) + tail_length()
    assert frame_bits(dlc, extended, worst_case_stuffing=False) == length + tail_length()


def test_frame_bits_known_values() -> None:
    assert frame_bits(0) == 55  # SYNC
    assert frame_bits(8) == 135
    assert frame_bits(0, worst_case_stuffing=False) == 47
    assert frame_bits(8, worst_case_stuffing=False) == 111
    assert frame_bits(8, extended=True) == 160
    assert frame_bits(0, extended=True) == 80
    assert frame_bits(8, extended=True, worst_case_stuffing=False) == 131


@pytest.mark.parametrize(
    ("can_id", "data"),
    [(0x080, b""), (0x000, bytes(8)), (0x7FF, b"\xff" * 8), (0x181, b"\x0f\x00\x00\x1f\x00\x00")],
)
def test_real_frames_stay_within_the_worst_case(can_id: int, data: bytes) -> None:
    head, tail = base_frame_bits(can_id, data)
    on_wire = len(stuff(head)) + len(tail)
    assert len(head) + len(tail) == frame_bits(len(data), worst_case_stuffing=False)
    assert frame_bits(len(data), worst_case_stuffing=False) <= on_wire <= frame_bits(len(data))


def test_frame_bits_rejects_fd_lengths() -> None:
    with pytest.raises(ConfigError, match="dlc"):
        frame_bits(12)
    with pytest.raises(ConfigError):
        frame_bits(-1)


def test_frame_time_seconds() -> None:
    assert frame_time(8, 1_000_000) == pytest.approx(135e-6)
    assert frame_time(8, 125_000, worst_case_stuffing=False) == pytest.approx(111 / 125_000)


# -- cycle load ------------------------------------------------------------------------------

ONE_AXIS = [FrameSpec(0, name="SYNC"), FrameSpec(4, name="RPDO"), FrameSpec(6), FrameSpec(8)]


def test_one_axis_cycle_bits() -> None:
    load = cycle_load(ONE_AXIS, 2500, 1_000_000)
    assert isinstance(load, BusLoad)
    assert load.bits_nominal == 47 + 79 + 95 + 111 == 332
    assert load.bits_worst == 55 + 95 + 115 + 135 == 400
    assert load.load_worst == pytest.approx(1.0)
    assert load.load_nominal == pytest.approx(0.83)
    assert load.max_cycle_rate_hz == 2500
    assert load.busy_time_worst_s == pytest.approx(400e-6)
    assert load.cycle_time_s == pytest.approx(400e-6)


def test_low_load_is_ok_without_warning() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert check_bus_load(cycle_load(ONE_AXIS, 1000, 1_000_000)) is LoadLevel.OK
        assert check_bus_load(cycle_load(ONE_AXIS, 2000, 1_000_000)) is LoadLevel.OK  # 80 % flat


def test_above_80_percent_warns() -> None:
    with pytest.warns(BusLoadWarning, match=r"400 bit .* 2500 Hz .*100\.00%"):
        assert check_bus_load(cycle_load(ONE_AXIS, 2500, 1_000_000)) is LoadLevel.HIGH


def test_above_100_percent_is_refused_with_what_fits() -> None:
    with pytest.raises(ConfigError) as info:
        check_bus_load(cycle_load(ONE_AXIS, 4000, 1_000_000), source="trial.toml")
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("trial.toml: 'cycle_rate_hz': ")
    assert "at most 2500 Hz at 1000000 bit/s" in message
    assert "at least 1600000 bit/s at 4000 Hz" in message
    with pytest.raises(ConfigError, match="at most 2500 Hz"):
        check_bus_load(cycle_load(ONE_AXIS, 2501, 1_000_000))


def test_two_axes_at_2000_hz() -> None:
    sync = [FrameSpec(0, name="SYNC")]
    full = sync + [FrameSpec(4), FrameSpec(6), FrameSpec(8)] * 2
    with pytest.raises(ConfigError, match="at most 1342 Hz"):
        check_bus_load(cycle_load(full, 2000, 1_000_000))
    # one 8-byte TPDO per axis, controlword + torque RPDO: 515 bit worst case, 103 %
    compact = sync + [FrameSpec(4), FrameSpec(8)] * 2
    assert cycle_load(compact, 2000, 1_000_000).bits_worst == 515
    with pytest.raises(ConfigError, match="at most 1941 Hz"):
        check_bus_load(cycle_load(compact, 2000, 1_000_000))
    # torque-only (INTEGER16) RPDOs as well: 475 bit, 95 %
    tight = sync + [FrameSpec(2), FrameSpec(8)] * 2
    with pytest.warns(BusLoadWarning):
        assert check_bus_load(cycle_load(tight, 2000, 1_000_000)) is LoadLevel.HIGH


def test_cycle_load_rejects_bad_rates() -> None:
    with pytest.raises(ConfigError, match="cycle_rate_hz"):
        cycle_load(ONE_AXIS, 0, 1_000_000)
    with pytest.raises(ConfigError, match="bitrate"):
        cycle_load(ONE_AXIS, 1000, 0)


# -- wire-time bus ---------------------------------------------------------------------------


def _channel() -> str:
    return f"test-busload-{uuid.uuid4().hex[:8]}"


@pytest.mark.parametrize(("worst", "bits"), [(True, 135), (False, 111)])
def test_wire_time_bus_takes_the_frame_time(worst: bool, bits: int) -> None:
    channel = _channel()
    frame = can.Message(arbitration_id=0x181, data=bytes(8), is_extended_id=False)
    with (
        can.Bus(interface="virtual", channel=channel, ignore_config=True) as rx,
        WireTimeBus(
            can.Bus(interface="virtual", channel=channel, ignore_config=True),
            125_000,
            worst_case_stuffing=worst,
        ) as tx,
    ):
        assert tx.frame_time_s(frame) == pytest.approx(bits / 125_000)
        start = time.perf_counter()
        for _ in range(100):
            tx.send(frame)
        elapsed = time.perf_counter() - start
        received = [rx.recv(0) for _ in range(100)]
    assert elapsed >= 100 * bits / 125_000
    assert all(msg is not None and msg.data == frame.data for msg in received)


def test_wire_time_bus_serialises_threads() -> None:
    frame = can.Message(arbitration_id=0x201, data=bytes(8), is_extended_id=False)
    with WireTimeBus(
        can.Bus(interface="virtual", channel=_channel(), ignore_config=True), 125_000
    ) as tx:

        def burst() -> None:
            for _ in range(20):
                tx.send(frame)

        start = time.perf_counter()
        threads = [threading.Thread(target=burst) for _ in range(2)]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
        elapsed = time.perf_counter() - start
    assert elapsed >= 40 * 135 / 125_000


def test_wire_time_bus_frame_kinds_and_shutdown() -> None:
    channel = _channel()
    tx = WireTimeBus(can.Bus(interface="virtual", channel=channel, ignore_config=True), 500_000)
    try:
        remote = can.Message(
            arbitration_id=0x701, is_extended_id=False, is_remote_frame=True, dlc=1
        )
        extended = can.Message(arbitration_id=0x1234567, data=bytes(8), is_extended_id=True)
        assert tx.frame_time_s(remote) == pytest.approx(55 / 500_000)  # no data field
        assert tx.frame_time_s(extended) == pytest.approx(160 / 500_000)
        with pytest.raises(can.CanOperationError):
            tx.send(can.Message(arbitration_id=1, data=bytes(12), is_fd=True))
        assert channel in can.interfaces.virtual.channels
    finally:
        tx.shutdown()
    assert channel not in can.interfaces.virtual.channels  # the inner bus was shut down
    tx.shutdown()  # twice is harmless
