"""A drive whose PDO mapping is fixed: the plan is the drive's own, read from its EDS.

A mapping is fixed when the EDS makes its mapping parameters (0x1600-0x1603, 0x1A00-0x1A03)
read-only: no SDO can remap them, so the link cannot configure :data:`~hil.link.pdo_plan.
STANDARD` or ``COMPACT``. The link then uses the PDOs the drive has (those valid in the EDS,
with their mapping) if they carry what the bench needs (:data:`NEEDED_TPDO`, :data:`NEEDED_RPDO`)
and the RPDOs nothing the link cannot fill; it refuses with what is missing otherwise. A PDO's
transmission type becomes synchronous (1) where the EDS lets it be written.

A fixed mapping may pad with dummy entries (CiA 301: a static data type 0x0002-0x0007,
sub-index 0, its length, e.g. 0x00060010 for 16 bits) where the EDS's [DummyUsage] allows
them: the link sends zeros there in an RPDO and skips them in a TPDO (CiA 301 defines dummies
for RPDOs; a TPDO's, which some stacks allow, is taken too). Every entry's length must be its
object's (or data type's).
"""

from __future__ import annotations

from hil.link.pdo_plan import (
    CONTROLWORD,
    POSITION_ACTUAL,
    STATUSWORD,
    SYNCHRONOUS,
    TARGET_TORQUE,
    VELOCITY_ACTUAL,
    PdoObject,
    PdoPlan,
    PdoSpec,
)
from kernel.errors import ConfigError
from protocols.codec import is_dummy_index
from protocols.od import Index, ObjectDictionary

__all__ = [
    "MODES_OF_OPERATION",
    "NEEDED_RPDO",
    "NEEDED_TPDO",
    "RPDO_FILLABLE",
    "fixed_plan",
    "mapping_is_fixed",
]

MODES_OF_OPERATION = PdoObject(Index.MODES_OF_OPERATION)
NEEDED_TPDO = (STATUSWORD, POSITION_ACTUAL, VELOCITY_ACTUAL)
"""What the drive must send every cycle: state, position and velocity."""
NEEDED_RPDO = (CONTROLWORD, TARGET_TORQUE)
"""What the link must send every cycle."""
RPDO_FILLABLE = (CONTROLWORD, TARGET_TORQUE, MODES_OF_OPERATION)
"""What the link can put in an RPDO (the mode: cyclic synchronous torque, 10)."""
COB_ID_INVALID = 1 << 31
_NAMES = {
    STATUSWORD: "statusword 0x6041",
    POSITION_ACTUAL: "position actual 0x6064",
    VELOCITY_ACTUAL: "velocity actual 0x606C",
    CONTROLWORD: "controlword 0x6040",
    TARGET_TORQUE: "target torque 0x6071",
}
_BASES = (
    ("RPDO", Index.RPDO1_COMMUNICATION, Index.RPDO1_MAPPING),
    ("TPDO", Index.TPDO1_COMMUNICATION, Index.TPDO1_MAPPING),
)


def _default(dictionary: ObjectDictionary, index: int, sub: int) -> int | None:
    if (index, sub) not in dictionary:
        return None
    value = dictionary.entry(index, sub).default
    return value if isinstance(value, int) else None


def mapping_is_fixed(dictionary: ObjectDictionary) -> bool:
    """True if no PDO mapping of the EDS can be written (every 0x16xx/0x1Axx sub 0 read-only
    or absent), and the EDS has at least one."""
    counts = [
        (mapping + n, 0)
        for _, _, mapping in _BASES
        for n in range(4)
        if (mapping + n, 0) in dictionary
    ]
    return bool(counts) and not any(dictionary.entry(*key).access.writable for key in counts)


def _specs(
    dictionary: ObjectDictionary, direction: str, com_base: int, map_base: int, source: str
) -> list[PdoSpec]:
    """The valid PDOs of one direction as the EDS defines them, each entry checked
    (:func:`_mapped`)."""
    specs = []
    for n in range(1, 5):
        com, mapping = com_base + n - 1, map_base + n - 1
        cob = _default(dictionary, com, 1)
        count = _default(dictionary, mapping, 0)
        if cob is None or count is None or cob & COB_ID_INVALID or count == 0:
            continue
        objects = []
        for sub in range(1, count + 1):
            entry = _default(dictionary, mapping, sub) or 0
            objects.append(
                _mapped(dictionary, entry, source, f"{direction}{n} mapping entry {sub}")
            )
        kind = _default(dictionary, com, 2)
        writable = (com, 2) in dictionary and dictionary.entry(com, 2).access.writable
        transmission = SYNCHRONOUS if writable or kind is None else kind
        specs.append(PdoSpec(n, tuple(objects), transmission))
    return specs


def _mapped(dictionary: ObjectDictionary, entry: int, source: str, key: str) -> PdoObject:
    """The object a mapping entry names, its length the one its data type has; a dummy entry
    (a static data type, CiA 301) only where the EDS's [DummyUsage] allows it.

    :raises ConfigError: naming ``source`` (the EDS), ``key`` (the PDO and entry) and why."""
    index, sub, bits = entry >> 16, (entry >> 8) & 0xFF, entry & 0xFF
    shown = f"0x{entry:08X}"
    if is_dummy_index(index):
        refused = dictionary.dummy_refusal(index, sub, bits)
        if refused:
            raise ConfigError(source, key, f"{refused}; it maps {shown}")
    elif (index, sub) in dictionary:
        length = dictionary.entry(index, sub).data_type.bits
        if length is not None and length != bits:  # variable length: mapped_object refuses it
            raise ConfigError(
                source, key, f"the object's own length ({length} bits); it maps {shown}"
            )
    return PdoObject(index, sub)


def fixed_plan(dictionary: ObjectDictionary, source: str) -> PdoPlan:
    """The drive's own PDOs as a plan, checked to carry what the bench needs.

    :raises ConfigError: naming ``source`` (the EDS) and what the fixed mapping lacks.
    """
    rpdos = _specs(dictionary, "RPDO", Index.RPDO1_COMMUNICATION, Index.RPDO1_MAPPING, source)
    tpdos = _specs(dictionary, "TPDO", Index.TPDO1_COMMUNICATION, Index.TPDO1_MAPPING, source)
    plan = PdoPlan("fixed", tuple(rpdos), tuple(tpdos))
    sent = {obj for p in tpdos for obj in p.objects}
    received = {obj for p in rpdos for obj in p.objects}
    missing = [_NAMES[o] for o in NEEDED_TPDO if o not in sent]
    missing += [_NAMES[o] for o in NEEDED_RPDO if o not in received]
    if missing:
        raise ConfigError(
            source, "PDO mapping", "a fixed mapping that carries what the bench needs (TPDOs: "
            "statusword, position, velocity; RPDOs: controlword, target torque); it lacks "
            + ", ".join(missing),
        )  # fmt: skip
    for spec in rpdos:
        foreign = [
            o for o in spec.objects if o not in RPDO_FILLABLE and not is_dummy_index(o.index)
        ]
        if foreign:
            where = ", ".join(f"0x{o.index:04X}:{o.subindex:02X}" for o in foreign)
            raise ConfigError(
                source, f"RPDO{spec.number} mapping",
                f"objects the bench can fill (controlword, target torque, mode, dummies); it "
                f"maps {where}",
            )  # fmt: skip
    for spec in tpdos:
        carries = [o for o in (POSITION_ACTUAL, VELOCITY_ACTUAL) if o in spec.objects]
        if carries and spec.transmission_type > 240:
            raise ConfigError(
                source, f"TPDO{spec.number} transmission type",
                f"synchronous (1-240) for the position and velocity it carries; it is "
                f"{spec.transmission_type} and not writable",
            )  # fmt: skip
    for kind, specs in (("RPDO", rpdos), ("TPDO", tpdos)):
        for spec in specs:
            try:  # every object mappable and typed
                spec.mapping(dictionary)
            except ConfigError as err:  # named by the EDS and the PDO, not the dictionary
                raise ConfigError(
                    source, f"{kind}{spec.number} mapping {err.key}", err.expected
                ) from None
    return plan
