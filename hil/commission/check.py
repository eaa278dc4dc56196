"""``hil check --drive FILE``: a drive against its description, and the bus's cycle timing,
without enabling the drive.

In order: the drive must not be enabled already (someone else would be driving it); the link
connects (NMT pre-operational, device type, CST support) and compares identity and units with
the description; the limits and the PDO plan are configured as a trial would configure them
and the PDOs read back by SDO; then the drive goes NMT operational, still SWITCH ON DISABLED (no
controlword is sent, no RPDO), and SYNC runs at the trial's rate for ``duration`` seconds on
the wall clock: each SYNC's round trip is the time until every synchronous TPDO of the plan has
arrived. The timing holds if no cycle went without its TPDOs and the 99th percentile of the
round trip is below the period (what a real-time trial needs before the controller's own time).
Last the drive is put back to NMT pre-operational, and its power state read again.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass, field
from pathlib import Path

from hil.bus import BusConfig
from hil.link.cia402 import CiA402Link
from hil.link.description import DriveDescription, Finding, load_description
from hil.link.pdo_plan import PLANS, STANDARD, PdoPlan, PdoSpec
from hil.link.port import FramePort
from kernel.errors import ConfigError, LinkError
from protocols import codec
from protocols.cia402 import PowerState
from protocols.errors import SdoAbortError
from protocols.od import Index

__all__ = ["CheckReport", "TimingReport", "check_drive", "check_on_bus"]

CHECK_WATCHDOG_CYCLES = 20
"""SYNC-loss limit written during the check [periods] (a real-time trial's)."""


@dataclass(frozen=True)
class TimingReport:
    """SYNC round trips of the check: cycles run, cycles without all TPDOs (within the
    period), round-trip times [s] of the others, the period [s]."""

    cycles: int
    lost: int
    round_trips: tuple[float, ...]
    period: float

    def percentile(self, q: float) -> float:
        """The q-th percentile (0..100) of the round trip [s] (NaN without samples)."""
        if not self.round_trips:
            return math.nan
        values = sorted(self.round_trips)
        return values[min(len(values) - 1, max(0, math.ceil(q / 100 * len(values)) - 1))]

    @property
    def ok(self) -> bool:
        """No cycle lost and the 99th percentile below the period."""
        return self.cycles > 0 and self.lost == 0 and self.percentile(99) < self.period

    def finding(self) -> Finding:
        median = statistics.median(self.round_trips) if self.round_trips else math.nan
        text = (
            f"cycle timing: {self.cycles} SYNCs at {1 / self.period:g} Hz: {self.lost} "
            f"without all TPDOs within the period; round trip median {median * 1e6:.0f} us, 99 % "
            f"{self.percentile(99) * 1e6:.0f} us, max {self.percentile(100) * 1e6:.0f} us "
            f"(period {self.period * 1e6:.0f} us)"
        )
        return Finding("cycle timing", self.ok, text)


@dataclass
class CheckReport:
    """Everything the check compared, in order; ``timing`` None if it did not get that far."""

    findings: list[Finding] = field(default_factory=list)
    timing: TimingReport | None = None

    @property
    def ok(self) -> bool:
        return bool(self.findings) and all(f.ok for f in self.findings)


def check_drive(
    port: FramePort,
    description: DriveDescription,
    *,
    rate: float,
    plan: PdoPlan = STANDARD,
    duration: float = 1.0,
    position_limits: tuple[float, float] | None = None,
    sdo_timeout: float = 0.5,
) -> CheckReport:
    """Check the drive ``description`` names on ``port``'s bus (see the module's text);
    ``plan``: the PDOs to configure where the drive's mapping can be written."""
    report = CheckReport()
    add = report.findings.append
    try:
        link = CiA402Link(
            port, description.node_id, plan=plan, description=description,
            sdo_timeout=sdo_timeout, state_timeout=1.0,
        )  # fmt: skip
    except ConfigError as err:
        add(Finding("PDO mapping", False, str(err)))
        return report
    before = _power_state(link)
    add(before)
    if not before.ok:
        return report
    try:
        info = link.connect()
    except LinkError as err:
        if link.readings:
            report.findings += description.compare(link.readings)
        if not link.readings or all(f.ok for f in report.findings):
            add(Finding("connect", False, str(err)))
        return report
    report.findings += description.compare(link.readings)
    add(
        Finding(
            "identity", True,
            f"device name {info.name or '(no 0x1008)'}, revision 0x{info.revision:08X}",
        )
    )  # fmt: skip
    add(
        Finding(
            "torque limit", True,
            f"max torque {info.max_torque:g} N m ({link.force_limit:g} N at the nut); "
            f"polarity {description.polarity:+d} (stated: only motion shows it)",
        )
    )  # fmt: skip
    link.sync_loss_cycles = CHECK_WATCHDOG_CYCLES
    try:
        link.configure(1.0 / rate, position_limits)
    except (LinkError, SdoAbortError) as err:
        add(Finding("configure", False, f"configure: {err}"))
        return report
    add(Finding("configure", True, f"configured: {_configured(link)}"))
    for kind, specs in (("RPDO", link.plan.rpdos), ("TPDO", link.plan.tpdos)):
        for spec in specs:
            add(_read_back(link, kind, spec))
    if not report.ok:
        return report
    port.send(codec.NMT_COB_ID, codec.encode_nmt(codec.NmtCommand.START, link.node_id))
    try:
        report.timing = _timing(port, link, rate, duration)
    finally:
        port.send(
            codec.NMT_COB_ID,
            codec.encode_nmt(codec.NmtCommand.ENTER_PRE_OPERATIONAL, link.node_id),
        )
    add(report.timing.finding())
    after = _power_state(link)
    add(Finding("not enabled", after.ok, after.text.replace("before the check", "after it")))
    return report


def check_on_bus(
    config: BusConfig,
    drive: Path,
    *,
    rate: float,
    pdo: str = STANDARD.name,
    duration: float = 1.0,
    position_limits: tuple[float, float] | None = None,
) -> tuple[DriveDescription, CheckReport]:
    """:func:`check_drive` for the description file ``drive`` on the bus ``config`` opens;
    ``pdo``: the name of the plan a trial would configure (:data:`~hil.link.pdo_plan.PLANS`)."""
    description = load_description(drive)
    with config.open() as bus:
        report = check_drive(
            FramePort(bus), description, rate=rate, plan=PLANS[pdo], duration=duration,
            position_limits=position_limits,
        )  # fmt: skip
    return description, report


def _power_state(link: CiA402Link) -> Finding:
    """The drive's power state by SDO: not OPERATION ENABLED, or the check stops."""
    try:
        state = link.power_state()
    except LinkError as err:
        return Finding("power state", False, str(err))
    enabled = state in (PowerState.OPERATION_ENABLED, PowerState.QUICK_STOP_ACTIVE)
    text = f"power state {state.name} before the check"
    if enabled:
        text += ": the drive is enabled, something else drives it; the check does not touch it"
    return Finding("power state", not enabled, text)


def _configured(link: CiA402Link) -> str:
    """What configure wrote that a reader of the check wants to see."""
    mapping = "the drive's fixed PDO mapping" if link.fixed_mapping else f"plan {link.plan.name}"
    watchdog = (
        f"SYNC-loss limit 0x{link.sync_loss_object[0]:04X}"
        if link.sync_loss_object is not None and link.sync_loss_object in link.dictionary
        else "no SYNC-loss object"
    )
    deadlines = [
        f"RPDO{p.number} deadline 0x{0x1400 + p.number - 1:04X}:05"
        for p in link.plan.rpdos
        if (Index.RPDO1_COMMUNICATION + p.number - 1, 5) in link.dictionary
    ]
    return ", ".join([mapping, watchdog, *deadlines])


def _read_back(link: CiA402Link, kind: str, spec: PdoSpec) -> Finding:
    """A configured PDO as the drive now has it: valid, its COB-ID, type and mapping."""
    rx = kind == "RPDO"
    com = (Index.RPDO1_COMMUNICATION if rx else Index.TPDO1_COMMUNICATION) + spec.number - 1
    mapping_index = (Index.RPDO1_MAPPING if rx else Index.TPDO1_MAPPING) + spec.number - 1
    name = f"{kind}{spec.number}"
    want = [obj.entry for obj in spec.mapping(link.dictionary)]
    try:
        cob = link.sdo.read_int(com, 1)
        transmission = link.sdo.read_int(com, 2)
        count = link.sdo.read_int(mapping_index, 0)
        got = [link.sdo.read_int(mapping_index, sub) for sub in range(1, count + 1)]
    except (LinkError, SdoAbortError) as err:
        return Finding(name, False, f"{name}: {err}")
    entries = " ".join(f"{e:08X}" for e in got)
    text = f"{name} 0x{cob & 0x7FF:03X} type {transmission}: {entries or 'nothing mapped'}"
    problems = []
    if cob & (1 << 31):
        problems.append("not valid")
    if got != want:
        problems.append(f"mapping is not {' '.join(f'{e:08X}' for e in want)}")
    if transmission != spec.transmission_type:
        problems.append(f"transmission type is not {spec.transmission_type}")
    return Finding(name, not problems, text + (f" ({'; '.join(problems)})" if problems else ""))


def _timing(port: FramePort, link: CiA402Link, rate: float, duration: float) -> TimingReport:
    """SYNC on the wall clock at ``rate`` for ``duration`` [s]: each SYNC's round trip."""
    period = 1.0 / rate
    cycles = max(1, round(duration * rate))
    sync = codec.SYNC_COB_ID
    port.wait_for(lambda: False, 0.05)  # NMT start taken; its own frames (none) drained
    port.drain()
    round_trips: list[float] = []
    lost = 0
    start = port.clock()
    for k in range(cycles):
        deadline = start + k * period
        port.wait_for(lambda: False, deadline - port.clock())
        link.begin_cycle()
        sent = port.clock()
        port.send(sync, b"")
        if port.wait_for(link.has_feedback, sent + period - port.clock()):
            round_trips.append(port.clock() - sent)
        else:
            lost += 1
    port.wait_for(lambda: False, period)
    return TimingReport(cycles, lost, tuple(round_trips), period)
