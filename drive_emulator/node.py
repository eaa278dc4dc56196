"""The emulated drive's CANopen node: CiA 301 communication and the CiA 402 CST drive.

:class:`DriveNode` owns the object store and the protocol machines (NMT, SDO server, PDOs,
power state machine) and steps its :class:`~drive_emulator.axis.EmulatedAxis` once per SYNC.
It does no I/O: :meth:`DriveNode.handle` takes one received frame and returns the frames to
send, :meth:`DriveNode.tick` does the time-driven work at the injected clock's time; the one
receive loop that puts a node on a bus is :func:`drive_emulator.host.serve`.

On each SYNC (after boot-up, in every NMT state: the drive's cycle follows the SYNC):
buffered synchronous RPDOs take effect (NMT operational only); the target torque 0x6071,
clamped to +-0x6072, goes to the axis in OPERATION ENABLED with mode 10 (the drive's own stop
torque in QUICK STOP ACTIVE and a braking FAULT REACTION ACTIVE, zero otherwise); the axis
advances by 0x1006; its feedback becomes 0x6064, 0x606C and 0x6077; the monitors run;
synchronous TPDOs go out (NMT operational only). Once the SYNC is answered the axis may begin
the next cycle (:meth:`DriveNode.prepare_cycle`, the time before the command latency): a
0x1006 written between two SYNCs then applies from the cycle after.

Faults (transition 13, EMCY, 0x603F/0x1001 latched, then the fault reaction 0x605E: braking
along a ramp, :mod:`drive_emulator.cycle_node`, FAULT once the axis stands still):
* SYNC loss: in OPERATION ENABLED or QUICK STOP ACTIVE, more than (0x2000 + 1/2) periods 0x1006
  of wall time since the last SYNC arrived (0x2000 = 0 disables) -> 0x8100, manufacturer byte
  0x01, missed periods; torque off at once (no SYNC, no cycle to brake with);
* software position limit: in OPERATION ENABLED, the braking distance reaching 0x607D:1/2 or
  beyond it moving further out -> 0x8612 (standing beyond it, or moving back in, is allowed);
* non-finite plant feedback -> 0x7300, torque off at once;
* a lost connection with the abort connection option 0x6007 = 1 (see below).
A braking reaction also ends (torque off) once the SYNC has been silent for
max(0x2000, :data:`SILENT_REACTION_CYCLES`) periods. Transient errors only send an EMCY: RPDO
too short 0x8210, too long 0x8220 (not processed either way), SYNC with more than one data byte
0x8240 (ignored), an RPDO value the object refuses 0x6320 (PDO not processed).

Lost connection, acted on in OPERATION ENABLED as 0x6007 says (0 nothing, 1 fault, 2 disable
voltage, 3 quick stop): leaving NMT OPERATIONAL (stop, pre-operational, resets), entering NMT
STOPPED or a reset from PRE-OPERATIONAL (fault code 0x8100, manufacturer byte 0x0A); a
heartbeat consumed by 0x1016 not received in time (EMCY 0x8130); an RPDO not received within
its event timer 0x140x:5 once received (EMCY 0x8250 and the target torque 0x6071 set to 0).
Every watchdog counts from the frames' arrival times (:meth:`DriveNode.handle`'s ``age``), not
from when a queued frame is processed.

What a master does to reach OPERATION ENABLED in CST (node id n):
1. wait for the boot-up 0x700+n [00]; in PRE-OPERATIONAL set by SDO (0x600+n) the cycle
   period 0x1006 [us] to its SYNC period, optionally 0x2000, 0x1017 and PDO remapping, and
   modes of operation 0x6060 = 10 (0x6061 follows at once);
2. NMT start [01 n] on 0x000, then send SYNC (0x080, no data) every 0x1006;
3. controlword 0x0006, 0x0007, 0x000F (or 0x0006 then 0x000F) by RPDO1 0x200+n
   [cw lo, cw hi, torque lo, torque hi] or by SDO 0x6040; the statusword (TPDO1 0x180+n, or
   SDO 0x6041) goes 0x0250 -> 0x0231 -> 0x0233 -> 0x1237;
4. every cycle: RPDO1 [0x0F, 0x00, target torque per mille] before the SYNC; TPDO1
   (statusword, position [counts]) and TPDO2 (velocity [counts/s], torque [per mille]) follow
   each SYNC;
5. after a fault (EMCY 0x80+n, statusword 0x021F then 0x0218): controlword 0x0080 (rising
   edge of bit 7) -> 0x0250 and the EMCY "error reset", then step 3 again.

All SI <-> drive-unit conversions go through :class:`protocols.units.DriveScaling`.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from pathlib import Path

import can

from drive_emulator.axis import EmulatedAxis
from drive_emulator.connection import ConnectionMonitor
from drive_emulator.cycle_node import STANDSTILL_VELOCITY, DriveCycle
from drive_emulator.emcy_node import ErrorState, Fault, detail_uint16, manufacturer_bytes
from drive_emulator.nmt import NmtAction, NmtSlave
from drive_emulator.od_node import ObjectStore
from drive_emulator.pdo_node import (
    CAN_ID_MASK,
    PdoConfig,
    PdoEngine,
    check_cob_id_change,
    check_eds_mappings,
    pdo_of_index,
    validate_pdo_write,
)
from drive_emulator.sdo_server import DEFAULT_TIMEOUT, SdoServer
from drive_emulator.state_machine import PowerStateMachine
from drive_emulator.status import statusword
from protocols import units
from protocols.abort_codes import AbortCode
from protocols.cia402 import (
    AbortConnectionOption,
    ControlCommand,
    OperationMode,
    PowerState,
    QuickStopOption,
)
from protocols.codec import (
    NMT_COB_ID,
    Function,
    NmtCommand,
    NmtState,
    cob_id,
    decode_nmt,
    encode_heartbeat,
)
from protocols.datatypes import Value
from protocols.error_codes import EmcyCode, ErrorRegister, ManufacturerCode
from protocols.errors import DecodeError, SdoAbortError
from protocols.od import EDS_NAME, Index, ObjectEntry, load

logger = logging.getLogger(__name__)

SUPPORTED_MODES = frozenset({OperationMode.NO_MODE, OperationMode.CYCLIC_SYNCHRONOUS_TORQUE})
"""Values 0x6060 accepts (0x6502 advertises CST only)."""
COMMUNICATION_OBJECTS = (0x1000, 0x1FFF)
"""Index range reloaded by NMT reset communication."""
_SYNC_COB_BITS = (1 << 30) | (1 << 29) | 0x1FFF_F800  # producer, 29-bit, reserved
SILENT_REACTION_CYCLES = 100
"""Cycle periods without SYNC after which a braking fault reaction ends (0x2000 when larger):
the emulated axis does not move without the SYNC that steps it."""


class DriveNode:
    """One emulated CiA 402 servo drive (CST) with node id ``node_id``.

    axis: the plant stepped once per SYNC;
    sync_loss_cycles: initial value of the SYNC-loss limit 0x2000 (missed SYNC periods that
    fault the drive, 0 = off), None for the EDS default; it survives NMT resets like a stored
    parameter;
    clock: monotonic time source [s] for heartbeat, watchdog and SDO timeouts;
    standstill_velocity: the standstill deadband 0x606F [rad/s] at start;
    sdo_timeout: idle time [s] after which a segmented SDO transfer is aborted;
    eds: the drive's EDS, default the shipped one (another drive: ``protocols/drives``); an
    object it lacks (0x2000, 0x6092) is a monitor or a motor datum that drive does not have.
    """

    def __init__(
        self,
        node_id: int,
        axis: EmulatedAxis,
        *,
        sync_loss_cycles: int | None = None,
        clock: Callable[[], float] = time.monotonic,
        standstill_velocity: float = STANDSTILL_VELOCITY,
        sdo_timeout: float = DEFAULT_TIMEOUT,
        eds: Path | None = None,
    ) -> None:
        self._axis = axis
        self._clock = clock
        self._sync_loss_default = sync_loss_cycles
        self._od = load(node_id, eds)
        self._store = ObjectStore(self._od, validate=self._validate, effect=self._written)
        self._errors = ErrorState(self._store)
        self._nmt = NmtSlave(node_id)
        self._power = PowerStateMachine()
        self._sdo = SdoServer(self._store, timeout=sdo_timeout)
        check_eds_mappings(self._store, EDS_NAME if eds is None else str(eds))
        self._pdo = PdoEngine(self._store)
        self._connection = ConnectionMonitor(self._store)
        self._cycle = DriveCycle(
            self._store, self._power, axis, standstill_velocity=standstill_velocity
        )
        self._out: list[can.Message] = []
        self._status_fresh = False  # the statusword was refreshed after the work of this step
        self._now = clock()
        self._next_heartbeat: float | None = None
        self._last_sync: float | None = None
        self._load_application()
        self._reload_pdos()

    # -- public view ----------------------------------------------------------------------
    @property
    def node_id(self) -> int:
        """CANopen node id (1..127)."""
        return self._nmt.node_id

    @property
    def nmt_state(self) -> NmtState | None:
        """NMT state, None before :meth:`boot`."""
        return self._nmt.state

    @property
    def power_state(self) -> PowerState:
        """CiA 402 power state."""
        return self._power.state

    @property
    def statusword(self) -> int:
        """Statusword 0x6041 as the drive reports it."""
        return self._store.get_int(Index.STATUSWORD)

    @property
    def scaling(self) -> units.DriveScaling:
        """SI <-> drive-unit scaling of this drive's axis."""
        return self._cycle.scaling

    @property
    def cycle_period(self) -> float:
        """Communication cycle period 0x1006 [s]: the plant step per SYNC."""
        return self._cycle.period

    def value(self, index: int, subindex: int = 0) -> Value:
        """Current value of an object (local access, no SDO rules); KeyError if absent."""
        return self._store.get(index, subindex)

    # -- entry points ---------------------------------------------------------------------
    def boot(self) -> list[can.Message]:
        """Finish initialisation: drive to SWITCH ON DISABLED, NMT to PRE-OPERATIONAL, and
        return the boot-up message (0x700 + id, data 0x00). Idempotent once booted."""
        if self._nmt.booted:
            return []
        return self._step(self._boot_up)

    def handle(self, msg: can.Message, age: float = 0.0) -> list[can.Message]:
        """Process one received frame that arrived ``age`` [s] ago (a frame queued while the
        node was busy); return the frames to send in answer. Never raises on malformed
        traffic; frames the node has no use for are ignored. Supervision (SYNC watchdog,
        heartbeat consumer, RPDO deadlines) counts from the arrival."""
        return self._step(lambda: self._dispatch(msg, self._now - age), skip_if_unchanged=True)

    def tick(self, behind: float = 0.0) -> list[can.Message]:
        """Time-driven work at ``clock()``: fault reaction, SDO timeout, SYNC watchdog,
        heartbeat and event-timer TPDOs. Call it often (:func:`~drive_emulator.host.serve`
        does, every poll interval). ``behind`` [s]: frames are still queued, the last one
        handled arrived that long ago; the watchdogs (SYNC, heartbeat, RPDO deadlines, the
        end of a braking reaction) judge as of its arrival, not of a time whose frames are
        still unread."""
        return self._step(lambda: self._timed(self._now - behind))

    def is_sync(self, msg: can.Message) -> bool:
        """True if ``msg`` is this node's SYNC (the COB-ID of 0x1005, 0x080 by default)."""
        return (
            msg.arbitration_id == self._sync_cob_id()
            and not msg.is_extended_id
            and not msg.is_remote_frame
            and not msg.is_error_frame
        )

    def sync_answered(self) -> None:
        """The answers to the SYNC just handled are on the bus: this node's TPDOs and those of
        the nodes it shares a host with, which a master in lockstep waits for as well (call it
        once they are sent). The RPDO deadlines then allow for the delay up to now instead of
        up to the end of :meth:`handle`."""
        self._connection.answer_sent(self._clock())

    def prepare_cycle(self) -> None:
        """Let the axis advance what of the coming cycle it can before the next command (call
        it after a SYNC's frames are sent and its ground truth is taken)."""
        self._axis.prepare(self._cycle.period)

    # -- plumbing -------------------------------------------------------------------------
    def _step(
        self, work: Callable[[], None], *, skip_if_unchanged: bool = False
    ) -> list[can.Message]:
        """Do ``work`` at ``clock()``, then refresh the statusword and send the event-driven
        TPDOs that are due. A frame that changed no object, no power state and no NMT state
        (a buffered synchronous RPDO, say) skips that: nothing of it can have changed, and
        the time-driven part (event timers) is the tick's."""
        self._now = self._clock()
        self._out = []
        self._status_fresh = False
        before = (self._store.changes, self._power.state, self._nmt.state)
        work()
        changed = not skip_if_unchanged or before != (
            self._store.changes,
            self._power.state,
            self._nmt.state,
        )
        if changed and self._nmt.booted:
            if not self._status_fresh:  # a SYNC refreshed it as its last act
                self._refresh_status()
            if self._nmt.pdo_allowed:
                for can_id, data in self._pdo.on_event(self._now):
                    self._emit(can_id, data)
        out, self._out = self._out, []
        return out

    def _emit(self, can_id: int, data: bytes) -> None:
        self._out.append(can.Message(arbitration_id=can_id, data=data, is_extended_id=False))

    def _dispatch(self, msg: can.Message, received: float) -> None:
        if not self._nmt.booted or msg.is_error_frame or msg.is_extended_id:
            return
        can_id = msg.arbitration_id
        data = bytes(msg.data)
        if msg.is_remote_frame:
            self._on_remote(can_id)
        elif can_id == NMT_COB_ID:
            self._on_nmt(data)
        elif can_id == self._sync_cob_id():
            self._on_sync(data, received)
        elif self._connection.watches(can_id):
            self._connection.heartbeat(can_id, received)
        elif can_id == cob_id(Function.SDO_RX, self.node_id) and self._nmt.sdo_allowed:
            response = self._sdo.request(data, self._now)
            if response is not None:
                self._emit(cob_id(Function.SDO_TX, self.node_id), response)
        elif self._nmt.pdo_allowed:
            config = self._pdo.rpdo_for(can_id)
            if config is not None:
                self._on_rpdo(config, data, received)

    def _timed(self, judged: float) -> None:
        """The tick's work; the watchdogs judge at ``judged`` [s, the node's clock]."""
        if not self._nmt.booted:
            return
        self._end_silent_reaction(judged)
        self._complete_fault_reaction()
        if self._nmt.sdo_allowed:
            abort = self._sdo.tick(self._now)
            if abort is not None:
                self._emit(cob_id(Function.SDO_TX, self.node_id), abort)
        self._watchdog(judged)
        self._supervise_connection(judged)
        self._heartbeat()

    # -- initialisation and NMT -----------------------------------------------------------
    def _load_application(self) -> None:
        """All objects to their defaults, motor data from the axis, drive restarted (its SYNC
        watchdog too: a reset communication leaves the drive application, and the time of the
        last SYNC its watchdog and a braking reaction go by, as they were)."""
        self._last_sync = None
        self._store.reset()
        self._cycle.load_motor_data()
        if self._sync_loss_default is not None and (Index.SYNC_LOSS_LIMIT, 0) in self._od:
            self._store.put(Index.SYNC_LOSS_LIMIT, 0, self._sync_loss_default)
        self._power.reset()

    def _boot_up(self) -> None:
        self._power.initialise()
        self._sdo.reset()
        self._reload_pdos()
        self._pdo.restart()
        self._connection.reload_heartbeat()
        self._nmt.boot()
        self._schedule_heartbeat()
        self._emit(cob_id(Function.HEARTBEAT, self.node_id), encode_heartbeat(NmtState.BOOT_UP))

    def _on_nmt(self, data: bytes) -> None:
        try:
            command, addressed = decode_nmt(data)
        except DecodeError:
            return
        before = self._nmt.state
        action = self._nmt.command(command, addressed)
        after = self._nmt.state
        if (before is NmtState.OPERATIONAL and after is not NmtState.OPERATIONAL) or (
            before is not after and after in (NmtState.STOPPED, None)
        ):
            self._left_operational(command)
        if action is NmtAction.RESET_APPLICATION:
            self._axis.command_torque(0.0)
            self._load_application()
            self._boot_up()
        elif action is NmtAction.RESET_COMMUNICATION:
            latched = self._store.get_int(Index.ERROR_REGISTER)  # describes the drive, kept
            self._store.reset(*COMMUNICATION_OBJECTS)
            self._store.put(Index.ERROR_REGISTER, 0, latched)
            self._boot_up()
        elif self._nmt.state is not before:
            self._pdo.restart()
            self._connection.restart_rpdos()
            if not self._nmt.sdo_allowed:
                self._sdo.reset()

    # -- SYNC and the drive cycle ---------------------------------------------------------
    def _sync_cob_id(self) -> int:
        return self._store.get_int(Index.COB_ID_SYNC) & CAN_ID_MASK

    def _on_sync(self, data: bytes, received: float) -> None:
        """The drive's cycle runs on every SYNC after boot-up (its clock follows the SYNC also
        in NMT STOPPED); RPDOs take effect and TPDOs go out in OPERATIONAL only."""
        if len(data) > 1:
            detail = manufacturer_bytes(ManufacturerCode.SYNC_LENGTH, bytes((len(data),)))
            self._transient(
                Fault(EmcyCode.UNEXPECTED_SYNC_LENGTH, ErrorRegister.COMMUNICATION, detail)
            )
            return
        self._watchdog(received)  # the gap before this SYNC, counted from arrivals
        self._last_sync = received if self._last_sync is None else max(received, self._last_sync)
        self._complete_fault_reaction()
        self._supervise_connection(received)  # at its arrival, as the watchdog
        if self._nmt.pdo_allowed:
            for config, pending in self._pdo.take_pending():
                self._apply_rpdo(config, pending)
        fault = self._cycle.run()
        if fault is not None:
            self._fault(fault)
        self._refresh_status()
        if self._nmt.pdo_allowed:
            for can_id, tpdo in self._pdo.on_sync(self._now):
                self._emit(can_id, tpdo)
        self._connection.sync_answered(received, self._clock())  # the TPDOs made (not _now)
        self._status_fresh = True

    def _watchdog(self, now: float) -> None:
        """The SYNC-loss monitor at ``now`` [s], from the arrival of the last SYNC."""
        if self._last_sync is None:
            return
        fault = self._cycle.sync_lost(now - self._last_sync)
        if fault is not None:
            self._last_sync = None
            self._fault(fault)

    def _end_silent_reaction(self, now: float) -> None:
        """A braking fault reaction ends once the SYNC that steps the axis has been silent for
        max(0x2000, SILENT_REACTION_CYCLES) periods by ``now`` [s] (or never came): torque
        off."""
        if self._power.state is not PowerState.FAULT_REACTION_ACTIVE:
            return
        if self._cycle.fault_reaction_done:
            return
        configured = 0  # a drive without 0x2000 (another EDS) waits the fixed time
        if (Index.SYNC_LOSS_LIMIT, 0) in self._od:
            configured = self._store.get_int(Index.SYNC_LOSS_LIMIT)
        limit = max(configured, SILENT_REACTION_CYCLES)
        last = self._last_sync
        if last is None or now - last > (limit + 0.5) * self._cycle.period:
            self._cycle.remove_torque()

    def _complete_fault_reaction(self) -> None:
        """FAULT REACTION ACTIVE -> FAULT (14) once the reaction is done."""
        if self._cycle.fault_reaction_done:
            self._power.fault_reaction_complete()

    # -- PDOs -----------------------------------------------------------------------------
    def _on_rpdo(self, config: PdoConfig, data: bytes, received: float) -> None:
        if len(data) != config.length:
            code = (
                EmcyCode.PDO_LENGTH_ERROR
                if len(data) < config.length
                else EmcyCode.PDO_LENGTH_EXCEEDED
            )
            detail = bytes((config.number, len(data), config.length))
            manufacturer = manufacturer_bytes(ManufacturerCode.RPDO_LENGTH, detail)
            self._transient(Fault(code, ErrorRegister.COMMUNICATION, manufacturer))
            return
        self._connection.rpdo(config.number, received)
        if config.synchronous:
            self._pdo.buffer(config, data)
        else:
            self._apply_rpdo(config, data)

    def _apply_rpdo(self, config: PdoConfig, data: bytes) -> None:
        """Write an RPDO's objects: all of them, or none when one refuses its value."""
        try:
            pairs = self._pdo.decode(config, data)
            for entry, value in pairs:
                self._store.check(entry, value)
        except (DecodeError, SdoAbortError) as err:
            index, subindex = (
                (err.index, err.subindex) if isinstance(err, SdoAbortError) else (0, 0)
            )
            detail = manufacturer_bytes(
                ManufacturerCode.RPDO_VALUE, detail_uint16(index) + bytes((subindex,))
            )
            self._transient(Fault(EmcyCode.SOFTWARE_PARAMETER_ERROR, ErrorRegister.GENERIC, detail))
            return
        for entry, value in pairs:
            self._store.write(entry, value, checked=True)

    def _on_remote(self, can_id: int) -> None:
        if not self._nmt.pdo_allowed:
            return
        config = self._pdo.tpdo_for(can_id)
        if config is None:
            return
        data = self._pdo.remote(config, self._now)
        if data is not None:
            self._emit(can_id, data)

    # -- errors ---------------------------------------------------------------------------
    def _fault(self, fault: Fault) -> None:
        """Transition 13: remove torque, latch the error, send EMCY."""
        if not self._power.fault():
            return
        logger.info("node %d: fault 0x%04X", self.node_id, fault.code)
        self._cycle.begin_fault_reaction(fault)
        self._send_emcy(self._errors.latch(fault.code, fault.register, fault.manufacturer))

    def _transient(self, error: Fault) -> None:
        """An error reported by EMCY only (the drive keeps running)."""
        self._send_emcy(self._errors.transient(error.code, error.register, error.manufacturer))

    def _send_emcy(self, data: bytes) -> None:
        emcy = self._errors.emcy_cob_id()
        if emcy is not None and self._nmt.emcy_allowed:
            self._emit(emcy, data)

    # -- status and heartbeat -------------------------------------------------------------
    def _refresh_status(self) -> None:
        mode = self._store.get_int(Index.MODES_OF_OPERATION_DISPLAY)
        bits = statusword(self._power, mode, self._cycle.internal_limit)
        self._store.put(Index.STATUSWORD, 0, bits)

    def _schedule_heartbeat(self) -> None:
        period = self._store.get_int(Index.PRODUCER_HEARTBEAT_TIME)
        self._next_heartbeat = (
            None if period == 0 else self._now + units.milliseconds_to_seconds(period)
        )

    def _heartbeat(self) -> None:
        state = self._nmt.state
        if self._next_heartbeat is None or state is None or self._now < self._next_heartbeat:
            return
        self._emit(cob_id(Function.HEARTBEAT, self.node_id), encode_heartbeat(state))
        period = units.milliseconds_to_seconds(self._store.get_int(Index.PRODUCER_HEARTBEAT_TIME))
        self._next_heartbeat += period
        if self._next_heartbeat <= self._now:  # fell behind: no burst of heartbeats
            self._next_heartbeat = self._now + period

    def _quick_stop_option(self) -> QuickStopOption:
        return QuickStopOption(self._store.get_int(Index.QUICK_STOP_OPTION_CODE))

    # -- store hooks ----------------------------------------------------------------------
    def _validate(self, entry: ObjectEntry, value: Value) -> None:
        """Object-specific write rules beyond the EDS limits (raise SdoAbortError)."""
        if not isinstance(value, int):
            return
        index, subindex = entry.index, entry.subindex
        if pdo_of_index(index) is not None:
            validate_pdo_write(self._store, entry, value)
        elif index == Index.COB_ID_SYNC and value & _SYNC_COB_BITS:
            raise SdoAbortError(AbortCode.INVALID_VALUE, index, subindex, "SYNC producer/29-bit id")
        elif index == Index.COB_ID_EMCY:
            check_cob_id_change(entry, self._store.get_int(index), value)
        elif index in (Index.MAX_TORQUE, Index.PROFILE_DECELERATION, Index.QUICK_STOP_DECELERATION):
            self._cycle.check_write(index, subindex, value)
        elif index == Index.MODES_OF_OPERATION and value not in SUPPORTED_MODES:
            raise SdoAbortError(AbortCode.INVALID_VALUE, index, subindex, "mode not supported")
        elif index == Index.SOFTWARE_POSITION_LIMIT:
            low = value if subindex == 1 else self._store.get_int(index, 1)
            high = value if subindex == 2 else self._store.get_int(index, 2)
            if low > high:
                raise SdoAbortError(AbortCode.MAX_LESS_THAN_MIN, index, subindex, "min above max")

    def _written(self, entry: ObjectEntry, value: Value) -> None:
        """Side effects of a write (SDO or RPDO)."""
        if not isinstance(value, int):
            return
        index = entry.index
        if index == Index.CONTROLWORD:
            transitions = self._power.controlword(value, self._quick_stop_option())
            if 15 in transitions:
                self._send_emcy(self._errors.clear())
            if 4 in transitions or 16 in transitions:
                self._last_sync = self._now  # enabling (re)starts the SYNC watchdog
        elif index == Index.MODES_OF_OPERATION:
            self._store.put(Index.MODES_OF_OPERATION_DISPLAY, 0, value)
        elif index == Index.PRODUCER_HEARTBEAT_TIME:
            self._schedule_heartbeat()
        elif index == Index.CONSUMER_HEARTBEAT_TIME:
            self._connection.reload_heartbeat()
        elif pdo_of_index(index) is not None:
            self._reload_pdos()

    # -- lost connection (0x6007) ---------------------------------------------------------
    def _reload_pdos(self) -> None:
        self._pdo.reload()
        self._connection.reload_rpdos(self._pdo.rpdos)

    def _supervise_connection(self, now: float) -> None:
        """Heartbeats and RPDOs not received in time by ``now`` [s] (the RPDOs allowing for the
        node's own delay in answering its last SYNC): EMCY, the RPDO's torque to zero, 0x6007."""
        for loss in self._connection.lost(now):
            if loss.rpdo:
                self._store.put(Index.TARGET_TORQUE, 0, 0)  # the stale command is dropped
                detail = bytes((loss.rpdo,)) + detail_uint16(loss.time_ms)
                code, which = EmcyCode.RPDO_TIMEOUT, ManufacturerCode.RPDO_DEADLINE
            else:
                detail = bytes((loss.node_id,)) + detail_uint16(loss.time_ms)
                code, which = EmcyCode.HEARTBEAT_ERROR, ManufacturerCode.HEARTBEAT_LOST
            self._connection_lost(
                Fault(code, ErrorRegister.COMMUNICATION, manufacturer_bytes(which, detail))
            )

    def _left_operational(self, command: NmtCommand) -> None:
        """The connection is aborted: NMT OPERATIONAL left (stop, pre-operational, a reset), or
        NMT STOPPED entered or a reset from any state (CiA 402's events for 0x6007; a drive
        enabled by SDO in PRE-OPERATIONAL gets no more commands once stopped)."""
        detail = manufacturer_bytes(ManufacturerCode.NMT_STATE_CHANGE, bytes((int(command),)))
        self._connection_lost(
            Fault(EmcyCode.COMMUNICATION, ErrorRegister.COMMUNICATION, detail), report=False
        )

    def _connection_lost(self, fault: Fault, *, report: bool = True) -> None:
        """The abort connection option 0x6007 in OPERATION ENABLED: none, fault (``fault``
        latched, the fault reaction), disable voltage or quick stop. ``report``: send the EMCY
        even when the drive does not fault."""
        option = self._store.get_int(Index.ABORT_CONNECTION_OPTION_CODE)
        acting = self._power.torque_enabled and option != AbortConnectionOption.NO_ACTION
        if acting and option == AbortConnectionOption.FAULT:
            self._fault(fault)
            return
        if report:
            self._transient(fault)
        if not acting:
            return
        if option == AbortConnectionOption.DISABLE_VOLTAGE:
            command = ControlCommand.DISABLE_VOLTAGE
        else:
            command = ControlCommand.QUICK_STOP
        self._power.controlword(int(command), self._quick_stop_option())
        if self._power.state is PowerState.SWITCH_ON_DISABLED:
            self._cycle.remove_torque()
