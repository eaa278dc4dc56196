"""Bus-load accounting from the CAN 2.0 frame format.

Frame lengths follow the data-frame layout of the Bosch CAN Specification 2.0 (1991), part A
(base frame, 11-bit identifier) and part B (extended frame, 29-bit identifier), and its bit
stuffing rule: after five consecutive bits of equal value the transmitter inserts one bit of
the opposite value, from the start of frame to the end of the CRC sequence. The worst-case
count of stuff bits, floor((g + 8 n - 1) / 4) for g = 34 (base) or 54 (extended) bits of header
and CRC and n data bytes, is the one of R. I. Davis, A. Burns, R. J. Bril and J. J. Lukkien,
"Controller Area Network (CAN) schedulability analysis: Refuted, revisited and revised",
Real-Time Systems 35(3), 239-272 (2007), in their transmission time C_m of a frame (the first
stuff bit comes after five equal bits, each further one after four, since the stuff bit starts
the next run); it corrects the floor((g + 8 n) / 5) of earlier analyses. The frame time is then

    C = (g + 8 n + 13 + floor((g + 8 n - 1) / 4)) / bitrate,

where the 13 unstuffed bits are the CRC delimiter (1), ACK slot and delimiter (2), end of frame
(7) and the intermission (3) before the next frame can start.

All times are in s, rates in Hz, bit rates in bit/s.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from enum import IntEnum
from typing import Final

from kernel.errors import ConfigError
from kernel.params import check_integer, check_number

__all__ = [
    "ERROR_FRAME_BITS",
    "MAX_DLC",
    "BusLoad",
    "BusLoadWarning",
    "FrameSpec",
    "LoadLevel",
    "check_bitrate",
    "check_bus_load",
    "cycle_load",
    "frame_bits",
    "frame_time",
]

# Fields of a data frame that are subject to bit stuffing, in bits (CAN 2.0 A / B).
#   base:     SOF 1, identifier 11, RTR 1, IDE 1, r0 1, DLC 4, CRC 15
#   extended: SOF 1, identifier 11, SRR 1, IDE 1, identifier 18, RTR 1, r1 1, r0 1, DLC 4, CRC 15
_STUFFED_HEADER_BASE: Final = 1 + 11 + 1 + 1 + 1 + 4 + 15  # 34
_STUFFED_HEADER_EXTENDED: Final = 1 + 11 + 1 + 1 + 18 + 1 + 1 + 1 + 4 + 15  # 54
# Fixed-form tail, never stuffed: CRC delimiter 1, ACK slot 1, ACK delimiter 1, EOF 7,
# intermission 3.
_UNSTUFFED_TAIL: Final = 1 + 1 + 1 + 7 + 3  # 13
#: Longest error frame on the wire, bits: error flag 6 superposed with up to 6 more, error
#: delimiter 8, intermission 3.
ERROR_FRAME_BITS: Final = 12 + 8 + 3
MAX_DLC: Final = 8


def frame_bits(dlc: int, extended: bool = False, worst_case_stuffing: bool = True) -> int:
    """Return the length on the wire of one CAN 2.0 data frame, bits, intermission included.

    :param dlc: number of data bytes, 0..8.
    :param extended: 29-bit identifier (CAN 2.0 B) instead of 11-bit.
    :param worst_case_stuffing: add the largest possible number of stuff bits,
        floor((g + 8 dlc - 1) / 4) with g = 34 (base) or 54 (extended) (Davis et al. 2007, see
        the module docstring); otherwise return the nominal length without stuff bits.

    Base frames: nominal 47 + 8 dlc, worst case 55 (dlc 0) to 135 (dlc 8). Extended frames:
    nominal 67 + 8 dlc, worst case 80 to 160.
    """
    check_integer("frame_bits", "dlc", dlc, "data bytes", at_least=0, at_most=MAX_DLC, strict=True)
    stuffed = (_STUFFED_HEADER_EXTENDED if extended else _STUFFED_HEADER_BASE) + 8 * dlc
    stuff_bits = (stuffed - 1) // 4 if worst_case_stuffing else 0
    return stuffed + stuff_bits + _UNSTUFFED_TAIL


def frame_time(
    dlc: int, bitrate: int, extended: bool = False, worst_case_stuffing: bool = True
) -> float:
    """Return the time one data frame holds the bus, s (:func:`frame_bits` / ``bitrate``)."""
    check_bitrate("frame_time", bitrate)
    return frame_bits(dlc, extended, worst_case_stuffing) / bitrate


def check_bitrate(source: str, bitrate: int) -> None:
    check_integer(source, "bitrate", bitrate, "bit/s", at_least=1, strict=True)


@dataclass(frozen=True)
class FrameSpec:
    """One data frame sent once per cycle.

    :param dlc: data bytes, 0..8.
    :param extended: 29-bit identifier.
    :param name: label for messages, e.g. ``"SYNC"`` or ``"TPDO1 axis 1"``.
    """

    dlc: int
    extended: bool = False
    name: str = ""

    def __post_init__(self) -> None:
        frame_bits(self.dlc, self.extended)  # validates dlc

    @property
    def bits_worst(self) -> int:
        """Length with worst-case stuffing, bits."""
        return frame_bits(self.dlc, self.extended, worst_case_stuffing=True)

    @property
    def bits_nominal(self) -> int:
        """Length without stuff bits, bits."""
        return frame_bits(self.dlc, self.extended, worst_case_stuffing=False)


@dataclass(frozen=True)
class BusLoad:
    """Bus load of a set of frames sent every cycle; build it with :func:`cycle_load`.

    :param frames: the frames of one cycle.
    :param cycle_rate_hz: cycles per second (SYNC rate), Hz.
    :param bitrate: bit rate, bit/s.
    :param bits_worst: bits a cycle with worst-case stuffing.
    :param bits_nominal: bits a cycle without stuff bits.
    """

    frames: tuple[FrameSpec, ...]
    cycle_rate_hz: float
    bitrate: int
    bits_worst: int
    bits_nominal: int

    @property
    def cycle_time_s(self) -> float:
        """Cycle period, s."""
        return 1.0 / self.cycle_rate_hz

    @property
    def busy_time_worst_s(self) -> float:
        """Time the frames of one cycle hold the bus with worst-case stuffing, s."""
        return self.bits_worst / self.bitrate

    @property
    def load_worst(self) -> float:
        """Fraction of the bus time used, worst-case stuffing (1.0 = saturated)."""
        return self.bits_worst * self.cycle_rate_hz / self.bitrate

    @property
    def load_nominal(self) -> float:
        """Fraction of the bus time used without stuff bits."""
        return self.bits_nominal * self.cycle_rate_hz / self.bitrate

    @property
    def max_cycle_rate_hz(self) -> int:
        """Highest whole cycle rate at which the worst case still fits this bit rate, Hz."""
        return self.bitrate // self.bits_worst if self.bits_worst else 0

    @property
    def min_bitrate(self) -> int:
        """Lowest bit rate at which the worst case fits this cycle rate, bit/s."""
        return math.ceil(self.bits_worst * self.cycle_rate_hz)


def cycle_load(frames: Sequence[FrameSpec], cycle_rate_hz: float, bitrate: int) -> BusLoad:
    """Add up the frames sent each cycle.

    :param frames: frames sent once per cycle (SYNC, RPDOs, TPDOs of every axis).
    :param cycle_rate_hz: cycle (SYNC) rate, Hz, > 0.
    :param bitrate: bit rate, bit/s.
    """
    check_bitrate("cycle_load", bitrate)
    rate = check_number("cycle_load", "cycle_rate_hz", cycle_rate_hz, "Hz", above=0.0)
    specs = tuple(frames)
    return BusLoad(
        frames=specs,
        cycle_rate_hz=rate,
        bitrate=bitrate,
        bits_worst=sum(f.bits_worst for f in specs),
        bits_nominal=sum(f.bits_nominal for f in specs),
    )


class BusLoadWarning(UserWarning):
    """The cyclic frames use more of the bus than is comfortable (default above 80 %)."""


class LoadLevel(IntEnum):
    """Verdict of :func:`check_bus_load`."""

    OK = 0
    HIGH = 1  # above the warning threshold, still fits


def check_bus_load(
    load: BusLoad, *, source: str = "bus load", warn_above: float = 0.8
) -> LoadLevel:
    """Judge a cycle's bus load with worst-case stuffing.

    :param load: from :func:`cycle_load`.
    :param source: names the trial file or preset in messages.
    :param warn_above: load fraction above which a :class:`BusLoadWarning` is issued.
    :returns: :attr:`LoadLevel.OK` or :attr:`LoadLevel.HIGH` (after warning).
    :raises ConfigError: if the worst case needs more than the whole bus; the message gives the
        highest cycle rate that fits at this bit rate and the bit rate this cycle rate needs.
    """
    check_number(source, "warn_above", warn_above, above=0.0, at_most=1.0)
    summary = (
        f"{load.bits_worst} bit a cycle with worst-case stuffing ({load.bits_nominal} nominal)"
        f" at {load.cycle_rate_hz:g} Hz is {load.load_worst:.2%} of {load.bitrate} bit/s"
    )
    if load.load_worst > 1.0:
        raise ConfigError(
            source,
            "cycle_rate_hz",
            f"at most {load.max_cycle_rate_hz} Hz at {load.bitrate} bit/s, or at least"
            f" {load.min_bitrate} bit/s at {load.cycle_rate_hz:g} Hz, or fewer or shorter frames:"
            f" {summary}",
        )
    if load.load_worst > warn_above:
        warnings.warn(BusLoadWarning(f"{source}: {summary}, above {warn_above:.0%}"), stacklevel=2)
        return LoadLevel.HIGH
    return LoadLevel.OK
