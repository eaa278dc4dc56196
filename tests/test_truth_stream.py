"""The ground-truth stream from the emulated drive to the runner: batched, deferred, complete."""

from __future__ import annotations

import time

from drive_emulator.truth_stream import TruthSender
from hil.recording.truth_receiver import TruthReceiver
from protocols.truth import AxisTruth, DriveTruth, TruthDecoder, encode


def _state(k: int) -> AxisTruth:
    return AxisTruth(
        cycle=k, t=k * 4e-4, motor_position=k * 1e-6, motor_velocity=0.01, load_position=k * 1e-6,
        load_velocity=0.01, friction_force=-33.0, applied_force=40.0, commanded_torque=0.05,
    )  # fmt: skip


def test_batched_records_all_arrive_in_order_when_deferred_and_pumped() -> None:
    got: list[DriveTruth] = []
    receiver = TruthReceiver(got.append, deferred=True)
    sender = TruthSender(receiver.path, batch_bytes=4096, batch_age=10.0)
    for k in range(300):
        sender.send(1, _state(k))
    time.sleep(0.2)
    assert got == []  # deferred: nothing is handed over until pumped
    # 300 records of ~80 bytes: the full 4 KiB batches went out, the rest waits in the sender
    pumped = 0
    while receiver.pump(7):
        pumped = len(got)
    assert 0 < pumped < 300 and pumped == receiver.records
    sender.close()
    receiver.close()
    assert [r.cycle for r in got] == list(range(300))
    assert got[123].motor_position == 123 * 1e-6 and got[-1].node_id == 1
    assert sender.sent == 300 and sender.dropped == 0


def test_without_batching_each_record_is_written_at_once() -> None:
    got: list[DriveTruth] = []
    receiver = TruthReceiver(got.append)  # handed over from the reading thread
    sender = TruthSender(receiver.path, batch_bytes=1, batch_age=0.0)
    for k in range(20):
        sender.send(2, _state(k))
    deadline = time.monotonic() + 2.0
    while len(got) < 20 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert [r.cycle for r in got] == list(range(20))  # before close
    sender.close()
    receiver.close()


def test_a_record_goes_through_the_stream_as_declared_and_malformed_ones_are_counted() -> None:
    decoder = TruthDecoder()
    wire = encode(_state(5), 3)
    assert list(decoder.feed(wire[:7])) == []  # a partial record waits for the rest
    [record] = decoder.feed(wire[7:])
    assert record == DriveTruth(**_fields(_state(5)), node_id=3)
    import msgpack

    bad = [
        msgpack.packb([1.0] * 3),  # too few values
        msgpack.packb(["x"] * 10),  # no numbers
        msgpack.packb([0, *[0.0] * 8, 1.5]),  # a node id that is no integer
        msgpack.packb([0, *[0.0] * 8, 128]),  # a node id out of 1..127
        msgpack.packb([-1, *[0.0] * 8, 1]),  # a cycle before the first
    ]
    assert list(decoder.feed(b"".join(bad) + wire)) == [record]
    assert decoder.malformed == 5


def _fields(state: AxisTruth) -> dict[str, float]:
    import dataclasses

    return {f.name: getattr(state, f.name) for f in dataclasses.fields(state)}
