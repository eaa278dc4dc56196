"""The CiA 402 backend of the drive link: a CANopen master for one drive in cyclic synchronous
torque mode (mode 10), paced by the SYNC that :mod:`hil.link.cyclic` produces.

Set-up is explicit and bounded: every SDO has a timeout, every state change is awaited with a
named timeout and fails with the state the drive is in. Conversions between SI and drive units
go through :class:`protocols.units.DriveScaling` only (a description's polarity too). Every
data type (SDO values, the PDO mappings) comes from the drive's object dictionary: the shipped
EDS unless one is given.

The link writes only objects the dictionary has, and manufacturer-specific ones (0x2000-0x5FFF)
only where it was told what they mean: the shipped EDS's SYNC-loss limit 0x2000, or what a
drive description (:mod:`hil.link.description`) names. With a description it takes the units
the drive lacks from it and checks those the drive reports against it; with a fixed PDO mapping
(:mod:`hil.link.fixed_pdo`) it uses the drive's own PDOs, zeros in an RPDO's dummy entries and
a TPDO's skipped.
"""

from __future__ import annotations

import contextlib
import math
import struct
from collections.abc import Callable

import can

from hil.link.base import DriveInfo, DriveLink, Feedback
from hil.link.description import DriveDescription
from hil.link.fixed_pdo import MODES_OF_OPERATION, fixed_plan, mapping_is_fixed
from hil.link.pdo_plan import (
    CONTROLWORD,
    ERROR_CODE,
    POSITION_ACTUAL,
    STANDARD,
    STATUSWORD,
    TARGET_TORQUE,
    TORQUE_ACTUAL,
    VELOCITY_ACTUAL,
    PdoObject,
    PdoPlan,
    PdoSpec,
)
from hil.link.port import FramePort
from hil.link.sdo_client import SdoClient
from kernel.errors import ConfigError, LinkError, LinkTimeoutError
from protocols import codec, units
from protocols.abort_codes import AbortCode
from protocols.cia402 import (
    ControlCommand,
    OperationMode,
    PowerState,
    Statusword,
    SupportedDriveModes,
    holds_quick_stop,
)
from protocols.errors import DecodeError, SdoAbortError
from protocols.od import Index, ObjectDictionary, load
from protocols.units import DriveScaling

CIA402_PROFILE = 402
COB_ID_INVALID = 1 << 31
COB_ID_NO_RTR = 1 << 30
"""CiA 301 PDO COB-ID bit 30: no remote transmission request on this PDO (1). The link keeps
what the drive's dictionary says: a drive without RTR refuses to have it switched on."""
_NO_SUCH_OBJECT = (AbortCode.OBJECT_DOES_NOT_EXIST, AbortCode.SUBINDEX_DOES_NOT_EXIST)


class CiA402Link(DriveLink):
    """Master side of one CiA 402 drive (node ``node_id``) reached through ``port``.

    plan: the cyclic PDO mapping to configure; lead [m/rev]: the screw lead when the drive has
    no feed constant 0x6092; force_limit [N]: the largest command at the nut, default (and at
    most) the drive's max torque 0x6072 as a force; state_timeout [s]: how long a power-state
    change may take; sync_loss_cycles: the drive's SYNC watchdog (0x2000) in missed cycles;
    dictionary: the drive's object dictionary (every data type the link reads, writes and
    maps), default the shipped EDS for ``node_id``: hand a real drive's own here;
    description: a real drive's description (its EDS, units, limits, manufacturer objects),
    which also gives the dictionary, the lead and the force limit unless they are given.
    """

    def __init__(
        self,
        port: FramePort,
        node_id: int,
        *,
        plan: PdoPlan = STANDARD,
        lead: float | None = None,
        force_limit: float | None = None,
        sdo_timeout: float = 0.5,
        state_timeout: float = 1.0,
        sync_loss_cycles: int = 100,
        on_emcy: Callable[[int, codec.Emcy], None] | None = None,
        dictionary: ObjectDictionary | None = None,
        description: DriveDescription | None = None,
    ) -> None:
        self.port = port
        self.node_id = codec.check_node_id(node_id)
        self.description = description
        shipped = dictionary is None and description is None
        if description is not None:
            if description.node_id != self.node_id:
                raise ConfigError(
                    description.source, "node_id", f"node {self.node_id}, the link's; it says "
                    f"{description.node_id}",
                )  # fmt: skip
            dictionary = description.dictionary() if dictionary is None else dictionary
            lead = description.feed_per_rev if lead is None else lead
            described = description.force_limit()
            if described is not None:
                force_limit = described if force_limit is None else min(force_limit, described)
        self.dictionary = load(self.node_id) if dictionary is None else dictionary
        if self.dictionary.node_id != self.node_id:
            raise ConfigError(
                f"node {self.node_id}",
                "dictionary",
                f"its own object dictionary, not node {self.dictionary.node_id}'s",
            )
        self._shipped = shipped
        self.sync_loss_object: tuple[int, int] | None = (
            (Index.SYNC_LOSS_LIMIT, 0)
            if shipped
            else (description.sync_loss_limit if description is not None else None)
        )
        """The object taking the SYNC-loss limit [missed periods], None: the drive has none
        that the link knows of (it then relies on the RPDO deadline 0x1400:5, if any)."""
        self.fixed_mapping = mapping_is_fixed(self.dictionary)
        if self.fixed_mapping:
            source = description.eds.name if description else f"node {self.node_id} dictionary"
            plan = fixed_plan(self.dictionary, source)
        self.plan = plan
        self._polarity = description.polarity if description is not None else 1
        # each PDO's mapping as the dictionary types it (a ConfigError now for an object it
        # lacks, before any frame)
        try:
            self._mappings = {p: p.mapping(self.dictionary) for p in (*plan.rpdos, *plan.tpdos)}
        except ConfigError as err:  # a description's EDS: named by its file
            if description is None:
                raise
            raise ConfigError(str(description.eds), err.key, err.expected) from None
        # per cyclic RPDO: COB-ID, mapping, what each object that carries a value carries
        # (_TORQUE, _MODE or the controlword) and the struct of the mapping, its dummy entries
        # pad bytes (the hot path of send_force)
        self._rpdo_layouts = [
            (
                codec.cob_id(_RPDO_FUNCTIONS[spec.number], self.node_id),
                self._mappings[spec],
                tuple(_rpdo_value_kind(obj) for obj in codec.carried(self._mappings[spec])),
                codec.pdo_struct(self._mappings[spec]),
            )
            for spec in plan.rpdos
        ]
        self.sdo = SdoClient(port, node_id, dictionary=self.dictionary, timeout=sdo_timeout)
        self.state_timeout = state_timeout
        self.sync_loss_cycles = sync_loss_cycles
        self._lead = lead
        if force_limit is not None and not (0.0 < force_limit < math.inf):
            raise ConfigError(
                f"node {self.node_id}", "force_limit", f"a force > 0 N, got {force_limit!r}"
            )
        self._limit_request = force_limit
        self._limit = 0.0
        self._on_emcy = on_emcy
        self.info: DriveInfo | None = None
        self.readings: dict[str, int | None] = {}
        self._feed: tuple[int | None, int | None] = (None, None)  # 0x6092 as read
        """What :meth:`connect` read of identity and units (None: the object is absent)."""
        self._scaling: DriveScaling | None = None
        self.emergencies: list[codec.Emcy] = []
        self._emcy_seen = 0
        self.boot_ups = 0
        self.heartbeats = 0
        self._controlword = int(ControlCommand.SHUTDOWN)
        self._statusword = 0
        self._error_code = 0
        self._position = 0.0
        self._velocity = 0.0
        self._force = 0.0
        self._waiting: set[int] = set()
        self._cyclic_tpdos = frozenset(  # the TPDOs every SYNC answers
            codec.cob_id(_TPDO_FUNCTIONS[p.number], self.node_id)
            for p in plan.tpdos
            if p.transmission_type <= 240
        )
        self._reports_status = plan.carries(STATUSWORD)
        self._fresh = False
        self._decoders: dict[int, Callable[[bytes], None]] = {}
        port.subscribe(codec.cob_id(codec.Function.EMCY, node_id), self._on_emcy_frame)
        port.subscribe(codec.cob_id(codec.Function.HEARTBEAT, node_id), self._on_heartbeat)

    # -- set-up ---------------------------------------------------------------------------
    def connect(self) -> DriveInfo:
        """NMT to pre-operational, check device type and CST support, read the scaling."""
        self._nmt(codec.NmtCommand.ENTER_PRE_OPERATIONAL)
        device_type = self.sdo.read_int(Index.DEVICE_TYPE)
        if device_type & 0xFFFF != CIA402_PROFILE:
            raise LinkError(
                f"node {self.node_id}: device type 0x{device_type:08X} is not a CiA 402 drive"
            )
        modes = self.sdo.read_int(Index.SUPPORTED_DRIVE_MODES)
        if not modes & SupportedDriveModes.CST:
            raise LinkError(
                f"node {self.node_id}: drive does not support cyclic synchronous torque"
            )
        described = self.description
        encoder_read = self.read_optional(Index.POSITION_ENCODER_RESOLUTION, 1)
        revolutions = self.read_optional(Index.POSITION_ENCODER_RESOLUTION, 2)
        encoder = encoder_read
        if encoder is None:
            if described is None:
                raise LinkError(f"node {self.node_id}: no encoder resolution 0x608F")
            encoder = described.counts_per_rev
        revolutions = 1 if revolutions is None else revolutions
        if revolutions != 1 or encoder <= 0:
            raise LinkError(
                f"node {self.node_id}: encoder resolution {encoder}/{revolutions} unsupported"
            )
        rated_read = self.read_optional(Index.MOTOR_RATED_TORQUE)
        rated = rated_read
        if rated is None and described is not None:
            rated = round(described.rated_torque * 1000.0)
        if not rated:
            raise LinkError(f"node {self.node_id}: motor rated torque 0x6076 is zero or absent")
        max_permille = self.read_optional(Index.MAX_TORQUE)
        lead = self._read_lead()
        name = (
            self.sdo.read(Index.MANUFACTURER_DEVICE_NAME)
            if (Index.MANUFACTURER_DEVICE_NAME, 0) in self.dictionary
            else ""
        )
        identity = [self.read_optional(Index.IDENTITY, sub) for sub in (1, 2, 3)]
        self.readings = {
            "vendor_id": identity[0],
            "product_code": identity[1],
            "rated_torque_mnm": rated_read,
            "counts_per_rev": encoder_read,
            "feed_um": self._feed[0],
            "feed_revs": self._feed[1],
        }
        if self._shipped:
            self._check_shipped_identity(identity[0], identity[1])
        if described is not None:
            wrong = [f.text for f in described.compare(self.readings) if not f.ok]
            if wrong:
                raise LinkError(
                    f"node {self.node_id} is not the drive {described.source} describes: "
                    + "; ".join(wrong)
                )
        self._scaling = DriveScaling.from_objects(encoder, rated, lead, self._polarity)
        if max_permille is None:
            limit = described.torque_limit if described is not None else None
            if limit is None:
                raise LinkError(
                    f"node {self.node_id}: no max torque 0x6072; give [limits] torque in the "
                    "drive description"
                )
            max_permille = self._scaling.max_torque_to_permille(limit, saturate=True)
        max_torque = self._scaling.permille_to_max_torque(max_permille)
        max_force = self._scaling.permille_to_max_force(max_permille)
        request = self._limit_request
        self._limit = max_force if request is None else min(request, max_force)
        self.info = DriveInfo(
            node_id=self.node_id,
            name=str(name),
            vendor_id=identity[0] or 0,
            product_code=identity[1] or 0,
            revision=identity[2] or 0,
            counts_per_rev=encoder,
            rated_torque=self._scaling.rated_torque,
            max_torque=max_torque,
            lead=lead,
        )
        return self.info

    def _check_shipped_identity(self, vendor: int | None, product: int | None) -> None:
        """Without a description or a dictionary the link takes the drive for the bench's
        emulated one (the shipped EDS, its manufacturer object 0x2000): the drive's identity
        0x1018 must be that EDS's, or nothing is written to it."""
        expected = [self.dictionary.entry(Index.IDENTITY, sub).default for sub in (1, 2)]
        if [vendor, product] != expected:

            def shown(values: list[object]) -> str:
                return ", ".join(f"0x{v:08X}" if isinstance(v, int) else "absent" for v in values)

            raise LinkError(
                f"node {self.node_id}: identity 0x1018 (vendor, product) "
                f"{shown([vendor, product])} is not the bench's emulated drive's "
                f"{shown(list(expected))}: give the drive's description (hil run --drive FILE, "
                "docs/real-drives.md)"
            )

    def read_optional(self, index: int, subindex: int = 0) -> int | None:
        """An integer object by SDO, None if the dictionary or the drive has no such object."""
        if (index, subindex) not in self.dictionary:
            return None
        try:
            return self.sdo.read_int(index, subindex)
        except SdoAbortError as err:
            if err.code in _NO_SUCH_OBJECT:
                return None
            raise

    def _read_lead(self) -> float:
        """The lead [m/rev] from the feed constant 0x6092, or the one given when the drive (or
        its dictionary) has none."""
        feed = ((Index.FEED_CONSTANT, 1), (Index.FEED_CONSTANT, 2))
        self._feed = (None, None)
        if all(entry in self.dictionary for entry in feed):
            try:
                feed_um = self.sdo.read_int(Index.FEED_CONSTANT, 1)
                revs = self.sdo.read_int(Index.FEED_CONSTANT, 2)
            except SdoAbortError as err:
                if err.code not in _NO_SUCH_OBJECT:
                    raise
            else:
                self._feed = (feed_um, revs)
                if feed_um <= 0 or revs <= 0:
                    raise LinkError(
                        f"node {self.node_id}: feed constant 0x6092 is {feed_um}/{revs}"
                    )
                return units.micrometres_to_lead(feed_um, revs)
        if self._lead is None:
            raise LinkError(
                f"node {self.node_id}: drive has no feed constant 0x6092; give the lead"
            )
        return self._lead

    def configure(
        self, cycle_period: float, position_limits: tuple[float, float] | None = None
    ) -> None:
        """Write, where the dictionary has them: the cycle period, the SYNC watchdog (the
        SYNC-loss object, the RPDO deadline 0x1400:5), the operation mode, the torque limit
        and the manufacturer objects of a description, the software position limits
        (``position_limits`` [m] at the nut, low and high, narrowed to a description's: the
        drive faults when its braking distance reaches them, and its fault reaction stops the
        axis) and the PDO plan, by SDO."""
        scaling = self._require_connected()
        limits = self._position_limits(position_limits)
        if limits is not None:
            low, high = limits
            if not low < high:
                raise LinkError(f"node {self.node_id}: position limits {low} >= {high} m")
            index: int = Index.SOFTWARE_POSITION_LIMIT
            if not self._writable(index, 1) or not self._writable(index, 2):
                raise LinkError(
                    f"node {self.node_id}: the drive has no writable software position limit "
                    "0x607D for the position limits asked for"
                )
            # the drive's own low and high: a polarity of -1 swaps them
            counts = sorted((scaling.position_to_counts(low), scaling.position_to_counts(high)))
            self.sdo.write(index, 1, counts[0])
            self.sdo.write(index, 2, counts[1])
        period_us = units.seconds_to_microseconds(cycle_period)
        self._write_if_writable(Index.COMMUNICATION_CYCLE_PERIOD, 0, period_us)
        if self.sync_loss_object is not None:
            self._write_if_writable(*self.sync_loss_object, self.sync_loss_cycles)
        deadline_ms = min(0xFFFF, math.ceil(self.sync_loss_cycles * cycle_period * 1000.0))
        for spec in self.plan.rpdos:  # the RPDO deadline (event timer), where there is one
            self._write_if_writable(Index.RPDO1_COMMUNICATION + spec.number - 1, 5, deadline_ms)
        mode = OperationMode.CYCLIC_SYNCHRONOUS_TORQUE
        self._write_if_writable(Index.MODES_OF_OPERATION, 0, mode)
        described = self.description
        if described is not None:
            if described.torque_limit is not None:
                permille = scaling.max_torque_to_permille(described.torque_limit, saturate=True)
                self._write_if_writable(Index.MAX_TORQUE, 0, permille)
            for index, sub, value in described.writes:
                self.sdo.write(index, sub, value)
        used_rpdos = {p.number for p in self.plan.rpdos}
        used_tpdos = {p.number for p in self.plan.tpdos}
        for number in range(1, 5):
            if number not in used_rpdos:
                self._disable_pdo(Index.RPDO1_COMMUNICATION + number - 1, number)
            if number not in used_tpdos:
                self._disable_pdo(Index.TPDO1_COMMUNICATION + number - 1, number)
        for spec in self.plan.rpdos:
            self._map(Index.RPDO1_COMMUNICATION, Index.RPDO1_MAPPING, spec, _RPDO_FUNCTIONS)
        self._decoders.clear()
        for spec in self.plan.tpdos:
            self._map(Index.TPDO1_COMMUNICATION, Index.TPDO1_MAPPING, spec, _TPDO_FUNCTIONS)
            can_id = codec.cob_id(_TPDO_FUNCTIONS[spec.number], self.node_id)
            self._decoders[can_id] = self._decoder(spec)
            self.port.subscribe(can_id, self._on_tpdo)

    def _position_limits(self, asked: tuple[float, float] | None) -> tuple[float, float] | None:
        """The trial's limits narrowed to the description's (either alone if one is None)."""
        described = self.description.position_limits if self.description else None
        if asked is None or described is None:
            return asked or described
        return max(asked[0], described[0]), min(asked[1], described[1])

    def _writable(self, index: int, subindex: int) -> bool:
        key = (index, subindex)
        return key in self.dictionary and self.dictionary.entry(*key).access.writable

    def _write_if_writable(self, index: int, subindex: int, value: int) -> bool:
        """Write an object the dictionary has writable; False (nothing sent) otherwise."""
        if not self._writable(index, subindex):
            return False
        self.sdo.write(index, subindex, value)
        return True

    def _disable_pdo(self, com_index: int, number: int) -> None:
        functions = _RPDO_FUNCTIONS if com_index < Index.TPDO1_COMMUNICATION else _TPDO_FUNCTIONS
        can_id = codec.cob_id(functions[number], self.node_id) | self._rtr_bit(com_index)
        self._write_if_writable(com_index, 1, COB_ID_INVALID | can_id)

    def _rtr_bit(self, com_index: int) -> int:
        """Bit 30 of the PDO's COB-ID as the dictionary (EDS default, DCF value) has it."""
        if (com_index, 1) not in self.dictionary:
            return 0
        value = self.dictionary.entry(com_index, 1).default
        return value & COB_ID_NO_RTR if isinstance(value, int) else 0

    def _map(
        self, com_base: int, map_base: int, spec: PdoSpec, functions: dict[int, codec.Function]
    ) -> None:
        """Remap one PDO as CiA 301 orders it: not valid, count 0, entries, count, transmission
        type, valid."""
        com, map_index = com_base + spec.number - 1, map_base + spec.number - 1
        mapping = self._mappings[spec]
        can_id = codec.cob_id(functions[spec.number], self.node_id) | self._rtr_bit(com)
        if not self._writable(com, 1):  # a fixed PDO: as the drive has it (fixed_pdo checked)
            return
        self.sdo.write(com, 1, COB_ID_INVALID | can_id)
        if not self.fixed_mapping:
            self.sdo.write(map_index, 0, 0)
            for sub, obj in enumerate(mapping, start=1):
                self.sdo.write(map_index, sub, obj.entry)
            self.sdo.write(map_index, 0, len(mapping))
        self._write_if_writable(com, 2, spec.transmission_type)
        self.sdo.write(com, 1, can_id)

    def enable(self) -> None:
        """NMT start, then fault reset (if faulted, once its fault reaction is over: CiA 402 takes
        none before), shutdown, switch on, enable operation."""
        self._require_connected()
        self._nmt(codec.NmtCommand.START)
        state = self.power_state()
        if state is PowerState.FAULT_REACTION_ACTIVE:
            self._await(PowerState.FAULT)  # a fault reset is taken in FAULT only (CiA 402)
        if state in (PowerState.FAULT, PowerState.FAULT_REACTION_ACTIVE):
            self._command(0)
            self._command(ControlCommand.FAULT_RESET)
            self._await(PowerState.SWITCH_ON_DISABLED)
        if self.power_state() == PowerState.QUICK_STOP_ACTIVE:
            self._command(ControlCommand.DISABLE_VOLTAGE)
            self._await(PowerState.SWITCH_ON_DISABLED)
        self._command(ControlCommand.SHUTDOWN)
        self._await(PowerState.READY_TO_SWITCH_ON)
        self._command(ControlCommand.SWITCH_ON)
        self._await(PowerState.SWITCHED_ON)
        self._command(ControlCommand.ENABLE_OPERATION)
        self._await(PowerState.OPERATION_ENABLED)
        self._emcy_seen = len(self.emergencies)  # what came before enabling is history

    def power_state(self) -> PowerState:
        """The drive's power state, read by SDO now."""
        statusword = self.sdo.read_int(Index.STATUSWORD)
        self._statusword = statusword
        try:
            return PowerState.from_statusword(statusword)
        except DecodeError as err:
            raise LinkError(f"node {self.node_id}: {err}") from err

    def _command(self, controlword: int) -> None:
        self._controlword = int(controlword)
        self.sdo.write(Index.CONTROLWORD, 0, self._controlword)

    def _await(self, wanted: PowerState) -> None:
        deadline = self.port.clock() + self.state_timeout
        while True:
            state = self.power_state()
            if state == wanted:
                return
            if self.port.clock() > deadline:
                raise LinkTimeoutError(
                    f"node {self.node_id}: drive stayed in {state.name} "
                    f"(statusword 0x{self._statusword:04X}) instead of {wanted.name} "
                    f"within {self.state_timeout:g} s"
                )
            self.port.wait_for(lambda: False, 0.002)

    def _nmt(self, command: codec.NmtCommand) -> None:
        self.port.send(codec.NMT_COB_ID, codec.encode_nmt(command, self.node_id))

    # -- cyclic ---------------------------------------------------------------------------
    def begin_cycle(self) -> None:
        self._waiting = set(self._cyclic_tpdos)
        self._fresh = False

    def has_feedback(self) -> bool:
        return not self._waiting

    def feedback(self) -> Feedback:
        return Feedback(
            position=self._position,
            velocity=self._velocity,
            force=self._force,
            statusword=self._statusword,
            fresh=not self._waiting,
        )

    def fault(self) -> str | None:
        """Why the drive is in FAULT (or its fault reaction), from the statusword of the
        feedback, with the error code of the emergency it sent since it was enabled; None
        while it is not faulted. (An EMCY alone may be a warning: the statusword decides.)"""
        if not (self._statusword & Statusword.FAULT and self._reports_status):
            return None
        codes = [f"0x{code:04X}" for code in self.fault_codes()]
        why = f", EMCY {', '.join(codes)}" if codes else ""
        return f"node {self.node_id}: drive faulted (statusword 0x{self._statusword:04X}{why})"

    def fault_codes(self) -> tuple[int, ...]:
        """The error codes of the emergencies sent since the drive was enabled, while the
        statusword says FAULT."""
        if not (self._statusword & Statusword.FAULT and self._reports_status):
            return ()
        return tuple(e.error_code for e in self.emergencies[self._emcy_seen :])

    @property
    def force_limit(self) -> float:
        """Largest force magnitude [N] sent: the one asked for, at most the drive's max torque."""
        return self._limit

    @property
    def error_code(self) -> int:
        """Error code 0x603F from the last feedback that carried it."""
        return self._error_code

    def _send_force(self, force: float) -> None:
        scaling = self._require_connected()
        permille = scaling.force_to_permille(force, saturate=True)
        controlword = self._controlword
        for can_id, mapping, kinds, layout in self._rpdo_layouts:
            values = [
                permille if k is _TORQUE else _CST if k is _MODE else controlword for k in kinds
            ]
            try:
                data = layout.pack(*values)
            except struct.error:
                data = codec.pack_pdo(mapping, values)  # raises the precise EncodeError
            self.port.send(can_id, data)

    def quick_stop(self) -> None:
        """Controlword quick stop, in the cyclic RPDO (when it carries the controlword) and by
        SDO; torque commands stop having an effect at once."""
        self._controlword = int(ControlCommand.QUICK_STOP)
        if self.plan.carries(CONTROLWORD):
            self._send_force(0.0)
        with contextlib.suppress(LinkError):  # the RPDO carried it; the watchdog is the last resort
            self._command(ControlCommand.QUICK_STOP)

    def disable(self) -> None:
        """Zero torque, then shutdown (torque off), then NMT pre-operational. A drive last seen
        holding in QUICK STOP ACTIVE, its stop done (0x605A 5-8; statusword bit 10), first gets
        disable voltage: shutdown is no transition out of it (CiA 402: 12 and 16 only). One
        still braking there is left to brake."""
        self._controlword = int(ControlCommand.SHUTDOWN)
        if self._scaling is not None:
            self._send_force(0.0)
        if holds_quick_stop(self._statusword):
            self._command(ControlCommand.DISABLE_VOLTAGE)
        self._command(ControlCommand.SHUTDOWN)
        self._nmt(codec.NmtCommand.ENTER_PRE_OPERATIONAL)

    # -- received frames ------------------------------------------------------------------
    def _decoder(self, spec: PdoSpec) -> Callable[[bytes], None]:
        """A decoder for one TPDO of the plan: one struct unpack (dummy entries skipped as pad
        bytes), then each value scaled to SI by the factors of :class:`DriveScaling` (the hot
        path of every cycle)."""
        scaling = self._require_connected()
        mapping = self._mappings[spec]
        layout = codec.pdo_struct(mapping)
        to_metres, to_metres_per_s, to_newtons = scaling.feedback_factors()
        setters: list[Callable[[int], None]] = []
        for mapped in codec.carried(mapping):
            obj = PdoObject(mapped.index, mapped.subindex)
            if obj == POSITION_ACTUAL:
                setters.append(lambda v: setattr(self, "_position", v * to_metres))
            elif obj == VELOCITY_ACTUAL:
                setters.append(lambda v: setattr(self, "_velocity", v * to_metres_per_s))
            elif obj == TORQUE_ACTUAL:
                setters.append(lambda v: setattr(self, "_force", v * to_newtons))
            elif obj == STATUSWORD:
                setters.append(lambda v: setattr(self, "_statusword", v))
            elif obj == ERROR_CODE:
                setters.append(lambda v: setattr(self, "_error_code", v))
            else:
                setters.append(lambda v: None)
        if not self.plan.carries(TORQUE_ACTUAL):
            self._force = math.nan
        size = layout.size

        def decode(data: bytes) -> None:
            if len(data) != size:
                raise DecodeError(f"TPDO needs {size} bytes, got {len(data)}")
            for setter, value in zip(setters, layout.unpack(data), strict=True):
                setter(value)

        return decode

    def _on_tpdo(self, msg: can.Message) -> None:
        decode = self._decoders.get(msg.arbitration_id)
        if decode is None:
            return
        try:
            decode(bytes(msg.data))
        except DecodeError:
            return  # a malformed TPDO counts as not received
        self._waiting.discard(msg.arbitration_id)

    def _on_emcy_frame(self, msg: can.Message) -> None:
        try:
            emcy = codec.decode_emcy(bytes(msg.data))
        except DecodeError:
            return
        self.emergencies.append(emcy)
        if self._on_emcy is not None:
            self._on_emcy(self.node_id, emcy)

    def _on_heartbeat(self, msg: can.Message) -> None:
        try:
            state = codec.decode_heartbeat(bytes(msg.data))
        except DecodeError:
            return
        if state == codec.NmtState.BOOT_UP:
            self.boot_ups += 1
        else:
            self.heartbeats += 1

    def _require_connected(self) -> DriveScaling:
        if self._scaling is None:
            raise LinkError(f"node {self.node_id}: not connected (call connect() first)")
        return self._scaling


_TORQUE, _MODE, _CONTROLWORD = "torque", "mode", "controlword"
_CST = int(OperationMode.CYCLIC_SYNCHRONOUS_TORQUE)


def _rpdo_value_kind(obj: codec.MappedObject) -> str:
    """What the link puts into an RPDO's object every cycle."""
    address = PdoObject(obj.index, obj.subindex)
    if address == TARGET_TORQUE:
        return _TORQUE
    if address == MODES_OF_OPERATION:
        return _MODE
    return _CONTROLWORD


_RPDO_FUNCTIONS = {
    1: codec.Function.RPDO1,
    2: codec.Function.RPDO2,
    3: codec.Function.RPDO3,
    4: codec.Function.RPDO4,
}
_TPDO_FUNCTIONS = {
    1: codec.Function.TPDO1,
    2: codec.Function.TPDO2,
    3: codec.Function.TPDO3,
    4: codec.Function.TPDO4,
}
