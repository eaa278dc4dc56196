"""What the ``/can/pdo`` and ``/log`` topics cost the recorder per controller cycle.

Records one lockstep bus trial (HapticMaster, no compensation, 2000 Hz; ``--plan`` standard or
compact) or takes ``--recording``, then replays its frames through
:class:`hil.recording.pdo_decoder.FrameDecoder` as the writer does (every frame, in the
recorded order), ``--repeats`` times, and prints the median cost per cycle of the decoding
alone, of the decoding plus the JSON of the records it gives, and, for scale, of the JSON of
the frames themselves (what the writer did per cycle for ``/can/frames`` before).

    python bench/bench_pdo_decoder.py [--plan standard|compact] [--duration S] [--repeats R]
                                      [--recording FILE.mcap]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path
from typing import Any

from hil.link.pdo_plan import PLANS
from hil.recording.log_topic import LogEntry, encode_log
from hil.recording.pdo_decoder import FrameDecoder
from hil.recording.reader import LOG_TIME, NO_CYCLE, read_recording
from hil.recording.schemas import CanFrame, Direction, encode_record
from hil.trial.prepare import prepare_trial
from hil.trial.runner import execute_trial
from hil.trial.spec import load_trial
from protocols.units import DriveScaling


def record(plan: str, duration: float, path: Path) -> Path:
    spec = load_trial("hapticmaster-pd-none").with_overrides(duration=duration, rate=2000.0)
    execute_trial(prepare_trial(replace(spec, pdo=plan), output=path))
    return path


def frames_of(path: Path) -> tuple[list[tuple[int, CanFrame]], int]:
    """The recording's frames as the recorder had them, and its number of cycles."""
    recording = read_recording(path)
    f = recording.frames
    columns = (f["cycle"], f["id"], f["extended"], f["remote"], f["dlc"], f["data"], f["direction"])
    frames = [(int(t), _frame(*row)) for t, *row in zip(f[LOG_TIME], *columns, strict=True)]
    return frames, len(recording.cycles)


def _frame(*row: Any) -> CanFrame:
    cycle, can_id, extended, remote, dlc, data, direction = row
    return CanFrame(
        cycle=None if cycle == NO_CYCLE else int(cycle), id=int(can_id), extended=bool(extended),
        remote=bool(remote), dlc=int(dlc), data=bytes(data), direction=Direction(str(direction)),
    )  # fmt: skip


def replay(frames: list[tuple[int, CanFrame]], decoder: FrameDecoder, encode: bool) -> float:
    """Seconds to decode every frame (and encode what it gives)."""
    started = time.perf_counter()
    for log_time, frame in frames:
        derived = decoder.frame(log_time, frame)
        if derived is not None and encode:
            for _, _, record in derived:
                encode_log(record) if isinstance(record, LogEntry) else encode_record(record)
    return time.perf_counter() - started


def median_us(run: Callable[[], float], repeats: int, cycles: int) -> float:
    return statistics.median(run() for _ in range(repeats)) / cycles * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plan", choices=sorted(PLANS), default="standard")
    parser.add_argument("--duration", type=float, default=2.0)
    parser.add_argument("--repeats", type=int, default=9)
    parser.add_argument("--recording", type=Path, default=None)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = args.recording or record(args.plan, args.duration, Path(tmp) / "trial.mcap")
        frames, cycles = frames_of(path)
    mappings = PLANS[args.plan].mappings(1)
    scaling = DriveScaling(4096, 1.0, 0.01)  # the factors only scale: any scaling costs alike

    def decoding(encode: bool) -> Callable[[], float]:
        return lambda: replay(frames, FrameDecoder(1, mappings, scaling), encode)

    def frames_json() -> float:
        started = time.perf_counter()
        for _, frame in frames:
            encode_record(frame)
        return time.perf_counter() - started

    decode = median_us(decoding(False), args.repeats, cycles)
    both = median_us(decoding(True), args.repeats, cycles)
    reference = median_us(frames_json, args.repeats, cycles)
    print(
        f"plan {args.plan}, {len(frames)} frames in {cycles} cycles, median of {args.repeats}: "
        f"decoding {decode:.2f} us/cycle, decoding + JSON {both:.2f} us/cycle "
        f"(the frames' own JSON: {reference:.2f} us/cycle)"
    )


if __name__ == "__main__":
    main()
