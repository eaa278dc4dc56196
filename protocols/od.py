"""The emulated drive's object dictionary, read from the EDS shipped in this package.

Both ends of the link read this one definition: the drive node keeps its values in it, the
controller's link takes every data type from it (SDO values, PDO mappings), a third-party master
can build its ``canopen`` nodes from :func:`eds_path`. :class:`Index` names every index the EDS
defines; :func:`load` turns the EDS into frozen, typed :class:`ObjectEntry` records (defaults
resolved for one node id) so that the rest of the bench never touches ``canopen``'s untyped
parser results.

Default PDOs (COB-IDs of the pre-defined connection set, n = node id):
RPDO1 0x200+n, type 255: controlword 0x6040 + target torque 0x6071 (4 bytes);
TPDO1 0x180+n, type 1: statusword 0x6041 + position actual value 0x6064 (6 bytes);
TPDO2 0x280+n, type 1: velocity actual value 0x606C + torque actual value 0x6077 (6 bytes);
RPDO2-4 and TPDO3-4 not valid and unmapped, for remapping by SDO (up to 8 objects, 8 bytes).
"""

from __future__ import annotations

import contextlib
import functools
import importlib.resources
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from enum import Enum, IntEnum
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING

from kernel.errors import ConfigError
from protocols.codec import check_node_id, dummy_object, is_dummy_index
from protocols.datatypes import DataType, Value
from protocols.errors import DecodeError

if TYPE_CHECKING:  # canopen parses the EDS; loaded when a dictionary is (the names are light)
    from canopen import objectdictionary as canopen_od

EDS_NAME = "drive.eds"
DRIVES_FOLDER = "drives"
"""Where the EDS files of the bench's other emulated drives are (``protocols/drives/*.eds``)."""


class Index(IntEnum):
    """Every object index of ``drive.eds``."""

    DEVICE_TYPE = 0x1000
    ERROR_REGISTER = 0x1001
    COB_ID_SYNC = 0x1005
    COMMUNICATION_CYCLE_PERIOD = 0x1006  # [us]
    MANUFACTURER_DEVICE_NAME = 0x1008
    COB_ID_EMCY = 0x1014
    CONSUMER_HEARTBEAT_TIME = 0x1016  # sub 1: producer node id << 16 | time [ms]
    PRODUCER_HEARTBEAT_TIME = 0x1017  # [ms]
    IDENTITY = 0x1018
    SDO_SERVER_PARAMETER = 0x1200
    RPDO1_COMMUNICATION = 0x1400
    RPDO2_COMMUNICATION = 0x1401
    RPDO3_COMMUNICATION = 0x1402
    RPDO4_COMMUNICATION = 0x1403
    RPDO1_MAPPING = 0x1600
    RPDO2_MAPPING = 0x1601
    RPDO3_MAPPING = 0x1602
    RPDO4_MAPPING = 0x1603
    TPDO1_COMMUNICATION = 0x1800
    TPDO2_COMMUNICATION = 0x1801
    TPDO3_COMMUNICATION = 0x1802
    TPDO4_COMMUNICATION = 0x1803
    TPDO1_MAPPING = 0x1A00
    TPDO2_MAPPING = 0x1A01
    TPDO3_MAPPING = 0x1A02
    TPDO4_MAPPING = 0x1A03
    SYNC_LOSS_LIMIT = 0x2000  # manufacturer: missed SYNC periods that fault the drive, 0 = off
    ABORT_CONNECTION_OPTION_CODE = 0x6007  # CiA 402: reaction to a lost connection
    ERROR_CODE = 0x603F
    CONTROLWORD = 0x6040
    STATUSWORD = 0x6041
    QUICK_STOP_OPTION_CODE = 0x605A
    FAULT_REACTION_OPTION_CODE = 0x605E
    MODES_OF_OPERATION = 0x6060
    MODES_OF_OPERATION_DISPLAY = 0x6061
    POSITION_ACTUAL_VALUE = 0x6064  # [counts]
    VELOCITY_ACTUAL_VALUE = 0x606C  # [counts/s]
    VELOCITY_THRESHOLD = 0x606F  # [counts/s]: standstill deadband
    VELOCITY_THRESHOLD_TIME = 0x6070  # [ms]: standstill lasts this long
    TARGET_TORQUE = 0x6071  # [per mille of rated torque]
    MAX_TORQUE = 0x6072  # [per mille of rated torque]
    TORQUE_DEMAND = 0x6074  # [per mille of rated torque]
    MOTOR_RATED_TORQUE = 0x6076  # [mN m]
    TORQUE_ACTUAL_VALUE = 0x6077  # [per mille of rated torque]
    SOFTWARE_POSITION_LIMIT = 0x607D  # sub 1 min, sub 2 max [counts]
    PROFILE_DECELERATION = 0x6084  # [counts/s^2]: the slow-down ramp
    QUICK_STOP_DECELERATION = 0x6085  # [counts/s^2]: the quick-stop ramp
    POSITION_ENCODER_RESOLUTION = 0x608F  # sub 1 increments, sub 2 motor revolutions
    FEED_CONSTANT = 0x6092  # sub 1 feed [um], sub 2 driving shaft revolutions
    SUPPORTED_DRIVE_MODES = 0x6502


class Access(Enum):
    """EDS ``AccessType``: what an SDO client may do with an entry."""

    CONST = "const"
    RO = "ro"
    WO = "wo"
    RW = "rw"

    @property
    def readable(self) -> bool:
        """True unless write-only."""
        return self is not Access.WO

    @property
    def writable(self) -> bool:
        """True for rw and wo."""
        return self in (Access.RW, Access.WO)


_ACCESS_ALIASES = {"rwr": Access.RW, "rww": Access.RW}


@dataclass(frozen=True)
class ObjectEntry:
    """One sub-entry of the dictionary (a VAR has subindex 0).

    ``low``/``high`` are the EDS limits (integers only, None if none given); ``default`` is the
    DefaultValue with ``$NODEID`` resolved (of a DCF: its ParameterValue, where it gives one).
    """

    index: int
    subindex: int
    name: str
    data_type: DataType
    access: Access
    pdo_mappable: bool
    default: Value
    low: int | None = None
    high: int | None = None

    @property
    def size(self) -> int | None:
        """Encoded size [bytes] or None for variable-length types."""
        return self.data_type.size


@dataclass(frozen=True)
class ObjectDictionary:
    """All entries of an EDS for one node id, keyed by (index, subindex); ``unsupported``: the
    entries of a foreign EDS left out for their data type (``0xIIII:SS``); ``dummies``: the
    static data types (0x0001-0x0007) its [DummyUsage] allows as dummy PDO mapping entries."""

    node_id: int
    entries: Mapping[tuple[int, int], ObjectEntry]
    unsupported: tuple[str, ...] = ()
    dummies: frozenset[int] = frozenset()

    def __contains__(self, key: object) -> bool:
        return key in self.entries

    def __iter__(self) -> Iterator[tuple[int, int]]:
        return iter(self.entries)

    def has_index(self, index: int) -> bool:
        """True if any entry exists at ``index``."""
        return index in self.indices

    @functools.cached_property
    def indices(self) -> frozenset[int]:
        """Every index present."""
        return frozenset(index for index, _ in self.entries)

    def allows_dummy(self, index: int) -> bool:
        """True if the EDS's [DummyUsage] lets a PDO map data type ``index`` as a dummy."""
        return index in self.dummies

    def dummy_refusal(self, index: int, subindex: int, bit_length: int) -> str:
        """Why a PDO mapping entry of the dummy ``index`` (a static data type, CiA 301) at
        ``subindex`` of ``bit_length`` cannot be mapped, as what was expected; empty if it
        can: a whole-byte data type 0x0002-0x0007 at sub-index 0 of its own length, which
        the EDS's [DummyUsage] allows."""
        if subindex != 0 or dummy_object(index, bit_length) is None:
            return (
                "a dummy of a whole-byte data type 0x0002-0x0007, sub-index 0 and its length "
                "(0x00060010: 16 bits)"
            )
        if not self.allows_dummy(index):
            return f"a dummy the EDS's [DummyUsage] allows (Dummy{index:04X} is not 1)"
        return ""

    def entry(self, index: int, subindex: int) -> ObjectEntry:
        """The entry at ``index:subindex``; KeyError if absent."""
        return self.entries[(index, subindex)]

    def subindices(self, index: int) -> tuple[int, ...]:
        """The defined subindices of ``index`` in ascending order."""
        return tuple(sorted(sub for idx, sub in self.entries if idx == index))


@contextlib.contextmanager
def eds_path() -> Iterator[Path]:
    """A file-system path to the shipped EDS, valid inside the ``with`` block."""
    resource = importlib.resources.files("protocols").joinpath(EDS_NAME)
    with importlib.resources.as_file(resource) as path:
        yield path


def shipped_drive_eds(name: str) -> Path:
    """The EDS file of another emulated drive shipped in ``protocols/drives`` (``NAME.eds``).

    :raises ConfigError: naming the shipped ones, for a name that is not shipped.
    """
    folder = Path(str(importlib.resources.files("protocols").joinpath(DRIVES_FOLDER)))
    path = folder / name
    if not path.is_file():
        names = ", ".join(sorted(p.name for p in folder.glob("*.eds")))
        raise ConfigError(str(path), "-", f"a drive EDS shipped with the bench: one of {names}")
    return path


def eds_text() -> str:
    """The text of the shipped EDS."""
    return importlib.resources.files("protocols").joinpath(EDS_NAME).read_text(encoding="ascii")


def load_canopen(node_id: int, eds: Path | None = None) -> canopen_od.ObjectDictionary:
    """An EDS parsed by ``canopen`` for ``node_id`` (what a canopen master uses): the shipped
    one, or the file ``eds`` (a real drive's own).

    :raises ConfigError: if ``eds`` cannot be read or parsed.
    """
    from canopen import objectdictionary as canopen_od

    check_node_id(node_id)
    if eds is not None:
        try:
            return canopen_od.import_od(str(eds), node_id)
        except Exception as err:  # canopen's parser raises what the file's content causes
            text = " ".join(str(err).split())
            raise ConfigError(str(eds), "-", f"an EDS file canopen can read ({text})") from err
    with eds_path() as path:
        return canopen_od.import_od(str(path), node_id)


@functools.lru_cache(maxsize=128)
def load(node_id: int, eds: Path | None = None) -> ObjectDictionary:
    """An EDS as typed entries, defaults resolved for ``node_id`` (1..127): the shipped one,
    or the file ``eds``, a real drive's own. The shipped EDS uses only the data types of
    :class:`~protocols.datatypes.DataType`; of another, the entries of other types (REAL32,
    say) are left out and listed in :attr:`ObjectDictionary.unsupported`. The data types its
    [DummyUsage] allows as PDO dummy entries are :attr:`ObjectDictionary.dummies`.

    :raises ConfigError: if ``eds`` cannot be read or parsed; DecodeError: for an entry of the
        shipped EDS this bench cannot type.
    """
    parsed = load_canopen(node_id, eds)
    source = EDS_NAME if eds is None else eds.name
    entries: dict[tuple[int, int], ObjectEntry] = {}
    unsupported: list[str] = []
    # canopen's parser makes each data type [DummyUsage] allows (DummyNNNN=1) an object at its
    # index: a dummy for PDO mappings, no value to serve
    dummies = frozenset(index for index in parsed if is_dummy_index(index))
    for index in parsed:
        if index in dummies:
            continue
        for var in _variables(parsed[index]):
            try:
                entry = _entry(var, source)
            except DecodeError:
                if eds is None:
                    raise
                unsupported.append(f"0x{var.index:04X}:{var.subindex:02X}")
                continue
            entries[(entry.index, entry.subindex)] = entry
    return ObjectDictionary(node_id, MappingProxyType(entries), tuple(unsupported), dummies)


def _variables(
    obj: canopen_od.ODVariable | canopen_od.ODRecord | canopen_od.ODArray,
) -> list[canopen_od.ODVariable]:
    from canopen import objectdictionary as canopen_od

    if isinstance(obj, canopen_od.ODVariable):
        return [obj]
    return [obj[sub] for sub in obj]


def _entry(var: canopen_od.ODVariable, source: str) -> ObjectEntry:
    where = f"{source} 0x{var.index:04X}:{var.subindex:02X}"
    try:
        data_type = DataType(var.data_type if var.data_type is not None else -1)
    except ValueError as err:
        raise DecodeError(f"{where}: unsupported data type {var.data_type!r}") from err
    access_name = var.access_type.lower()
    access = _ACCESS_ALIASES.get(access_name) or Access(access_name)
    default: Value
    # a DCF's ParameterValue (the value the device is configured with) over its DefaultValue
    raw_default: object = var.value if getattr(var, "value", None) is not None else var.default
    if data_type.is_integral:
        if not isinstance(raw_default, int):
            raise DecodeError(f"{where}: DefaultValue missing or not an integer")
        default = raw_default
    elif data_type is DataType.VISIBLE_STRING:
        default = raw_default if isinstance(raw_default, str) else ""
    else:
        default = raw_default if isinstance(raw_default, bytes) else b""
    return ObjectEntry(
        index=var.index,
        subindex=var.subindex,
        name=var.name,
        data_type=data_type,
        access=access,
        pdo_mappable=bool(var.pdo_mappable),
        default=default,
        low=var.min,
        high=var.max,
    )
