"""A drive description: what the operator states about one real drive, read strictly from TOML.

The link (:class:`hil.link.cia402.CiA402Link`) takes from it the drive's object dictionary (the
vendor's EDS or DCF), the node id, the units the drive cannot tell or that must be checked
against what it tells (rated torque 0x6076, counts per revolution 0x608F, feed per revolution
0x6092, polarity), the limits it configures (torque 0x6072, software position limits 0x607D)
and the manufacturer-specific objects (0x2000-0x5FFF) it may write: only those named here.
``hil check --drive FILE`` compares the drive with it; ``hil run --drive FILE`` runs with it.

File format (every key checked; ``docs/real-drives.md`` explains each)::

    eds = "vendor.eds"          # EDS or DCF, relative to this file (or a protocols/drives name)
    node_id = 3
    [identity]                  # optional; default: the EDS's 0x1018:1/0x1018:2
    vendor_id = 0x00000000
    product_code = 0x00000B02
    [units]
    rated_torque = 0.272        # N m, the 1000 per mille reference (0x6076)
    counts_per_rev = 4096       # position counts a motor revolution (0x608F)
    feed_per_rev = 0.0102       # m a motor revolution at the nut (0x6092)
    polarity = 1                # -1: the drive's positive direction is the bench's negative
    [limits]
    torque = 1.0                # N m at the motor: 0x6072 and the largest command sent
    position = [-0.05, 0.10]    # m at the nut: 0x607D (the trial's own, if narrower, wins)
    [manufacturer]              # only objects 0x2000-0x5FFF named here are ever written
    sync_loss_limit = "0x2000"  # the object taking the SYNC-loss limit in missed periods
    [manufacturer.write]
    "0x2100:01" = 5             # written as it stands, at configure
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

from kernel.errors import ConfigError
from kernel.tables import Table, read_toml
from protocols import od
from protocols.od import Index, ObjectDictionary

__all__ = [
    "MANUFACTURER_RANGE",
    "DriveDescription",
    "Finding",
    "load_description",
    "parse_address",
]

MANUFACTURER_RANGE = range(0x2000, 0x6000)
"""Manufacturer-specific indices (CiA 301): their meaning is the vendor's."""

_ADDRESS = re.compile(r"^0x([0-9A-Fa-f]{4})(?::([0-9A-Fa-f]{2}))?$")


@dataclass(frozen=True)
class Finding:
    """One item a check compares: what, whether it holds, and the words for it."""

    item: str
    ok: bool
    text: str


@dataclass(frozen=True)
class DriveDescription:
    """One drive as its description file states it; SI (N m, m, m/rev)."""

    source: str
    eds: Path
    node_id: int
    rated_torque: float
    counts_per_rev: int
    feed_per_rev: float
    polarity: int = 1
    vendor_id: int | None = None
    product_code: int | None = None
    torque_limit: float | None = None
    position_limits: tuple[float, float] | None = None
    velocity_limit: float | None = None
    """[m/s] at the nut: the controller side's speed limit for this machine (``limits.velocity``
    of a trial on it, unless the trial gives its own)."""
    force_slew_limit: float | None = None
    """[N/s] at the nut: the controller side's force slew limit (``limits.force_slew``)."""
    sync_loss_limit: tuple[int, int] | None = None
    writes: tuple[tuple[int, int, int], ...] = ()
    """Manufacturer objects written at configure: (index, subindex, value)."""

    def dictionary(self) -> ObjectDictionary:
        """The drive's object dictionary, from its EDS/DCF for this node id."""
        return od.load(self.node_id, self.eds)

    def identity(self) -> tuple[int, int]:
        """(vendor id, product code) the drive must report in 0x1018: the description's,
        else the EDS's defaults."""
        dictionary = self.dictionary()

        def stated(value: int | None, sub: int) -> int:
            if value is not None:
                return value
            if (Index.IDENTITY, sub) not in dictionary:
                return 0
            default = dictionary.entry(Index.IDENTITY, sub).default
            return default if isinstance(default, int) else 0

        return stated(self.vendor_id, 1), stated(self.product_code, 2)

    def force_limit(self) -> float | None:
        """The torque limit as a force at the nut [N] (None: no torque limit given)."""
        if self.torque_limit is None:
            return None
        return self.torque_limit * 2.0 * math.pi / self.feed_per_rev

    def compare(self, read: dict[str, int | None]) -> list[Finding]:
        """What the drive reported (``vendor_id``, ``product_code``, ``rated_torque_mnm``,
        ``counts_per_rev``, ``feed_um``, ``feed_revs``; None: the object is absent) against
        this description."""
        vendor, product = self.identity()
        findings = []
        for key, stated, what in (
            ("vendor_id", vendor, "vendor id 0x1018:1"),
            ("product_code", product, "product code 0x1018:2"),
        ):
            value = read.get(key)
            ok = value is None or value == stated
            shown = "absent" if value is None else f"0x{value:08X}"
            findings.append(Finding(what, ok, f"{what} {shown}, described 0x{stated:08X}"))
        rated = read.get("rated_torque_mnm")
        described = round(self.rated_torque * 1000.0)
        if rated is None:
            findings.append(
                Finding("rated torque", True, f"no 0x6076: the described {described} mN m")
            )
        else:
            findings.append(
                Finding(
                    "rated torque",
                    rated == described,
                    f"rated torque 0x6076 {rated} mN m, described {described} mN m",
                )
            )
        counts = read.get("counts_per_rev")
        if counts is None:
            text = f"no 0x608F: the described {self.counts_per_rev} counts/rev"
            findings.append(Finding("encoder", True, text))
        else:
            findings.append(
                Finding(
                    "encoder",
                    counts == self.counts_per_rev,
                    f"encoder 0x608F {counts} counts/rev, described {self.counts_per_rev}",
                )
            )
        feed, revs = read.get("feed_um"), read.get("feed_revs")
        lead_um = self.feed_per_rev * 1e6
        if feed is None or revs is None:
            text = f"no 0x6092: the described feed {lead_um:g} um/rev"
            findings.append(Finding("feed", True, text))
        else:
            ok = revs > 0 and abs(feed / revs - lead_um) <= 0.5
            text = f"feed constant 0x6092 {feed}/{revs} um/rev, described {lead_um:g} um/rev"
            findings.append(Finding("feed", ok, text))
        return findings


def parse_address(text: object, source: str, key: str) -> tuple[int, int]:
    """``"0x2000"`` or ``"0x2100:01"`` as (index, subindex)."""
    match = _ADDRESS.match(text) if isinstance(text, str) else None
    if match is None:
        raise ConfigError(
            source, key, f"an object address like '0x2000' or '0x2100:01', got {text!r}"
        )
    return int(match.group(1), 16), int(match.group(2) or "0", 16)


def _manufacturer(
    address: tuple[int, int], dictionary: ObjectDictionary, source: str, key: str, *, value: int
) -> None:
    """A manufacturer object the description names: in range, in the EDS, writable, and the
    value within its data type and EDS limits."""
    index, sub = address
    where = f"0x{index:04X}:{sub:02X}"
    if index not in MANUFACTURER_RANGE:
        raise ConfigError(source, key, f"a manufacturer object 0x2000-0x5FFF, got {where}")
    if address not in dictionary:
        raise ConfigError(source, key, f"an object of the drive's EDS; it has no {where}")
    entry = dictionary.entry(index, sub)
    if not entry.access.writable or not entry.data_type.is_integral:
        raise ConfigError(source, key, f"a writable integer object; {where} is not")
    low, high = entry.data_type.value_range
    low = low if entry.low is None else max(low, entry.low)
    high = high if entry.high is None else min(high, entry.high)
    if not low <= value <= high:
        raise ConfigError(source, key, f"a value of {where} in [{low}, {high}], got {value}")


def _eds(raw: str, base: Path, source: str) -> Path:
    """The EDS/DCF named by the description: relative to it, else a shipped drive EDS."""
    path = Path(raw)
    if not path.is_absolute():
        path = base / path
    if path.is_file():
        return path
    if raw == od.EDS_NAME:
        with od.eds_path() as shipped:
            return Path(shipped)
    try:
        return od.shipped_drive_eds(raw)
    except ConfigError:
        raise ConfigError(source, "eds", f"an EDS or DCF file; {path} is not there") from None


def load_description(path: Path) -> DriveDescription:
    """Read and check a drive description file (and load the EDS it names).

    :raises ConfigError: naming the file and the key.
    """
    source = str(path)
    root = Table(read_toml(path), source)
    eds = _eds(root.string("eds"), path.parent, source)
    node_id = root.integer("node_id", at_least=1, at_most=127)
    dictionary = od.load(node_id, eds)
    identity = root.table("identity", required=False)
    vendor = product = None
    if identity is not None:
        top = 2**32 - 1
        vendor = (
            identity.integer("vendor_id", at_least=0, at_most=top)
            if identity.has("vendor_id")
            else None
        )
        product = (
            identity.integer("product_code", at_least=0, at_most=top)
            if identity.has("product_code")
            else None
        )
        identity.finish()
    units = root.table("units")
    assert units is not None
    rated = units.number("rated_torque", above=0.0, unit="N m")
    counts = units.integer("counts_per_rev", at_least=1, at_most=2**31 - 1)
    feed = units.number("feed_per_rev", above=0.0, unit="m/rev")
    polarity = units.integer("polarity", 1, at_least=-1, at_most=1)
    if polarity == 0:
        raise units.error("polarity", "1 or -1, got 0")
    units.finish()
    limits = root.table("limits", required=False)
    torque = position = velocity = slew = None
    if limits is not None:
        if limits.has("velocity"):
            velocity = limits.number("velocity", above=0.0, unit="m/s")
        if limits.has("force_slew"):
            slew = limits.number("force_slew", above=0.0, unit="N/s")
        torque = limits.number("torque", above=0.0, unit="N m") if limits.has("torque") else None
        if limits.has("position"):
            low, high = limits.numbers("position", length=2, unit="m")
            if not low < high:
                raise limits.error("position", f"[low, high] with low < high, got {[low, high]}")
            position = (low, high)
        limits.finish()
    sync_loss, writes = _manufacturer_table(root, dictionary, source)
    root.finish()
    return DriveDescription(
        source=source, eds=eds, node_id=node_id, rated_torque=rated, counts_per_rev=counts,
        feed_per_rev=feed, polarity=polarity, vendor_id=vendor, product_code=product,
        torque_limit=torque, position_limits=position, velocity_limit=velocity,
        force_slew_limit=slew, sync_loss_limit=sync_loss, writes=writes,
    )  # fmt: skip


def _manufacturer_table(
    root: Table, dictionary: ObjectDictionary, source: str
) -> tuple[tuple[int, int] | None, tuple[tuple[int, int, int], ...]]:
    """The ``[manufacturer]`` table: the SYNC-loss limit's object and the objects to write."""
    table = root.table("manufacturer", required=False)
    if table is None:
        return None, ()
    sync_loss = None
    if table.has("sync_loss_limit"):
        key = table.key("sync_loss_limit")
        sync_loss = parse_address(table.raw("sync_loss_limit"), source, key)
        _manufacturer(sync_loss, dictionary, source, key, value=1)
    writes = []
    write = table.table("write", required=False)
    if write is not None:
        for name in write.names():
            key = write.key(name)
            address = parse_address(name, source, key)
            value = write.raw(name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(source, key, f"an integer, got {value!r}")
            _manufacturer(address, dictionary, source, key, value=value)
            writes.append((*address, write.integer(name)))
        write.finish()
    table.finish()
    return sync_loss, tuple(writes)
