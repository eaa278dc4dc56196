"""The drive application of one SYNC cycle: torque in, plant step, feedback out, monitors.

:class:`DriveCycle` is the CiA 402 CST "drive" behind the communication: it turns the target
torque 0x6071 into a torque command for the axis (only in OPERATION ENABLED with mode 10,
clamped to +-0x6072), steps the axis by the cycle period 0x1006, writes the feedback into
0x6064/0x606C/0x6077 and runs the monitors (software position limits, SYNC loss). A monitor
that trips returns a :class:`~drive_emulator.emcy_node.Fault`; carrying it out (state machine,
EMCY) is the node's job.

Stops (:mod:`drive_emulator.braking`): in QUICK STOP ACTIVE (0x605A) and in FAULT REACTION
ACTIVE (0x605E, unless the reaction is "disable drive function" or the fault leaves nothing to
brake with) the drive brakes the axis itself along a ramp to zero (0x6084 slow-down, 0x6085
quick stop, or at the torque limit 0x6072), and the stop ends at standstill (the encoder moved
no more than 0x606F times 0x6070 within 0x6070): the quick stop in SWITCH ON DISABLED (options
1-4) or holding in QUICK STOP ACTIVE (5-8); the fault reaction in FAULT
(:attr:`DriveCycle.fault_reaction_done`).

Software position limits 0x607D, in OPERATION ENABLED: the drive faults (0x8612) when the
distance it needs to stop at the fault reaction's deceleration (no more than the max torque
0x6072 gives the inertia) reaches a limit, moving
outwards (faster than the deadband 0x606F, judged on the encoder over 0x6070), so that its
fault reaction ends the motion at the limit; and beyond a limit moving outwards. Standing
beyond a limit, or moving back in, is allowed. All unit conversions go through
:class:`protocols.units.DriveScaling`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from drive_emulator.axis import AxisFeedback, EmulatedAxis
from drive_emulator.braking import MotionWindow, StopRamp, allowed_counts, braking_distance
from drive_emulator.emcy_node import Fault, detail_int32, detail_uint16, manufacturer_bytes
from drive_emulator.od_node import ObjectStore
from drive_emulator.state_machine import PowerStateMachine
from protocols import units
from protocols.abort_codes import AbortCode
from protocols.cia402 import FaultReactionOption, OperationMode, PowerState, QuickStopOption
from protocols.datatypes import DataType
from protocols.error_codes import EmcyCode, ErrorRegister, ManufacturerCode
from protocols.errors import SdoAbortError
from protocols.od import Index

STANDSTILL_VELOCITY = 0.3
"""Default standstill deadband [rad/s] (0x606F): far above a tacho's noise (0.035 rad/s rms on
the HapticMaster preset), well below any motion a trial commands (0.5 mm/s at its nut)."""
QUICK_STOP_SHARE = 0.25
"""Default quick-stop deceleration 0x6085: this share of what the peak torque gives the axis."""
SLOW_DOWN_SHARE = 0.05
"""Default slow-down deceleration 0x6084: this share of what the peak torque gives the axis."""

_Q = QuickStopOption
_F = FaultReactionOption
_SLOW_DOWN = (_Q.SLOW_DOWN_RAMP, _Q.SLOW_DOWN_RAMP_STAY)
_QUICK_STOP = (_Q.QUICK_STOP_RAMP, _Q.QUICK_STOP_RAMP_STAY)
_DECELERATIONS = (Index.PROFILE_DECELERATION, Index.QUICK_STOP_DECELERATION)


_SETTING_KEYS = tuple(
    (int(index), 0)
    for index in (
        Index.COMMUNICATION_CYCLE_PERIOD,
        Index.VELOCITY_THRESHOLD,
        Index.VELOCITY_THRESHOLD_TIME,
        Index.FAULT_REACTION_OPTION_CODE,
        Index.PROFILE_DECELERATION,
        Index.QUICK_STOP_DECELERATION,
        Index.MAX_TORQUE,
    )
)


@dataclass(frozen=True)
class _Settings:
    """The monitors' figures: standstill window [cycles] and deadband [counts within it], the
    fault reaction's deceleration [rad/s^2] (its ramp, or what 0x6072 gives the inertia when
    that is less; None: coasting), the cycle period [s]."""

    window_cycles: int
    allowed: float
    fault_deceleration: float | None
    period: float


class DriveCycle:
    """Steps ``axis`` once per SYNC for the drive whose objects are in ``store``.

    standstill_velocity: |velocity| [rad/s] under which the axis counts as standing (the
    velocity threshold 0x606F when the drive starts).
    """

    def __init__(
        self,
        store: ObjectStore,
        power: PowerStateMachine,
        axis: EmulatedAxis,
        *,
        standstill_velocity: float,
    ) -> None:
        self._store = store
        self._power = power
        self._axis = axis
        self._standstill_velocity = standstill_velocity
        self.scaling = units.DriveScaling(axis.counts_per_rev, axis.rated_torque)
        self.peak_permille = self.scaling.max_torque_to_permille(axis.max_torque, saturate=True)
        """The amplifier's peak torque [per mille]: the largest max torque 0x6072 takes."""
        self.internal_limit = False  # the last target was clamped to 0x6072 (statusword bit 11)
        self._period_us = -1  # 0x1006 [us] that self._period [s] was converted from
        self._period = 0.0
        self._velocity = 0.0  # [rad/s] measured in the last cycle
        self._stop: StopRamp | None = None  # the drive's own stop, while one runs
        self._stop_state: PowerState | None = None  # the state it belongs to
        self._motion = MotionWindow()
        self._reaction_brakes = False  # the fault reaction under way brakes the axis
        self._reaction_stopped = False  # ... and has brought it to rest
        self._ahead: float | None = None  # the reaction's first torque, commanded at the fault
        self._radians_per_count = units.TWO_PI / axis.counts_per_rev
        self._settings_raw: tuple[object, ...] = ()
        self._settings_cache = _Settings(1, 1.0, None, 1.0)

    @property
    def period(self) -> float:
        """Communication cycle period 0x1006 [s]: the plant step per SYNC."""
        raw = self._store.get_int(Index.COMMUNICATION_CYCLE_PERIOD)
        if raw != self._period_us:
            self._period = units.microseconds_to_seconds(raw)
            self._period_us = raw
        return self._period

    def load_motor_data(self) -> None:
        """Motor objects from the axis: 0x6072 (its peak torque), 0x6076, 0x608F:1, 0x6092:1,
        the decelerations 0x6084/0x6085 (shares of what the peak torque gives the axis' inertia)
        and the standstill deadband 0x606F."""
        scaling = self.scaling
        self._store.put(Index.MAX_TORQUE, 0, self.peak_permille)
        rated = scaling.rated_torque_millinewton_metres()
        self._store.put(Index.MOTOR_RATED_TORQUE, 0, rated)
        od = self._store.od
        if (Index.POSITION_ENCODER_RESOLUTION, 1) in od:
            self._store.put(Index.POSITION_ENCODER_RESOLUTION, 1, self._axis.counts_per_rev)
        if (Index.FEED_CONSTANT, 1) in od:  # a drive may not know the screw (no 0x6092)
            self._store.put(Index.FEED_CONSTANT, 1, units.lead_to_micrometres(self._axis.lead))
        peak_deceleration = self._axis.max_torque / self._axis.inertia
        for index, share in (
            (Index.QUICK_STOP_DECELERATION, QUICK_STOP_SHARE),
            (Index.PROFILE_DECELERATION, SLOW_DOWN_SHARE),
        ):
            raw = scaling.angular_acceleration_to_counts(share * peak_deceleration, saturate=True)
            self._store.put(index, 0, max(1, raw))
        threshold = scaling.angular_velocity_to_counts(self._standstill_velocity, saturate=True)
        self._store.put(Index.VELOCITY_THRESHOLD, 0, units.saturate(threshold, DataType.UNSIGNED16))
        self.internal_limit = False

    def check_write(self, index: int, subindex: int, value: int) -> None:
        """The drive application's rules for a value about to be written, whatever its EDS's
        limits: the max torque 0x6072 at most the amplifier's peak (SdoAbortError 0x06090031
        above it); a deceleration 0x6084/0x6085 above zero (0x06090032: a stop along a ramp of
        zero never ends, and its braking distance has none)."""
        if index == Index.MAX_TORQUE and value > self.peak_permille:
            raise SdoAbortError(
                AbortCode.VALUE_TOO_HIGH, index, subindex, f"above the peak {self.peak_permille}"
            )
        if index in _DECELERATIONS and value <= 0:
            raise SdoAbortError(AbortCode.VALUE_TOO_LOW, index, subindex, "deceleration of 0")

    def run(self) -> Fault | None:
        """One cycle: command, advance, feedback, monitors."""
        self._axis.command_torque(self.torque_command())
        self._axis.advance(self.period)
        return self._feedback(self._axis.feedback())

    def torque_command(self) -> float:
        """Torque [N m] for this cycle; records 0x6074 and the internal-limit flag."""
        self.internal_limit = False
        state = self._power.state
        if state is PowerState.OPERATION_ENABLED:
            self._stop = None
            demand = 0
            if self._store.get_int(Index.MODES_OF_OPERATION_DISPLAY) == (
                OperationMode.CYCLIC_SYNCHRONOUS_TORQUE
            ):
                target = self._store.get_int(Index.TARGET_TORQUE)
                limit = self._store.get_int(Index.MAX_TORQUE)
                demand = max(-limit, min(limit, target))
                self.internal_limit = demand != target
            self._store.put(Index.TORQUE_DEMAND, 0, demand)
            return self.scaling.permille_to_torque(demand)
        stop = self._stop_for(state)
        if stop is None:
            self._store.put(Index.TORQUE_DEMAND, 0, 0)
            return 0.0
        if self._ahead is not None:  # commanded when the reaction began, for this cycle
            torque, self._ahead = self._ahead, None
            return torque
        bound = self.scaling.permille_to_max_torque(self._store.get_int(Index.MAX_TORQUE))
        torque = stop.torque(self._velocity, self.period, bound)
        demand = self.scaling.torque_to_permille(torque, saturate=True)
        self._store.put(Index.TORQUE_DEMAND, 0, demand)
        return torque

    def begin_fault_reaction(self, fault: Fault) -> None:
        """Transition 13 was taken for ``fault``: brake as 0x605E says, the first braking torque
        commanded at once (it is the next cycle's), or (option 0, or a fault that leaves nothing
        to brake with) remove the torque at once."""
        self._stop = None
        self._reaction_stopped = False
        self._reaction_brakes = fault.brake and self._fault_deceleration() is not None
        if not self._reaction_brakes:
            self.remove_torque()
            return
        self._ahead = None
        torque = self.torque_command()  # the first braking torque, commanded now
        self._axis.command_torque(torque)
        self._ahead = torque

    @property
    def fault_reaction_done(self) -> bool:
        """True once the fault reaction has ended: torque removed, or the axis braked to rest."""
        return not self._reaction_brakes or self._reaction_stopped

    def remove_torque(self) -> None:
        """Zero torque at once (the axis coasts), no demand, no limit, no stop under way."""
        self._axis.command_torque(0.0)
        self._store.put(Index.TORQUE_DEMAND, 0, 0)
        self.internal_limit = False
        self._stop = None
        self._reaction_brakes = False
        self._ahead = None

    def sync_lost(self, elapsed: float) -> Fault | None:
        """The SYNC-loss monitor, ``elapsed`` [s] of wall time after the last SYNC arrived.

        Trips while the drive applies torque (OPERATION ENABLED, a quick stop) once more than
        (0x2000 + 1/2) cycle periods have passed; 0x2000 = 0 disables it, and a drive without
        0x2000 has no such monitor (it watches its master through 0x1016 and 0x1400:5). Without
        SYNC the emulated axis cannot run its cycle: the fault removes the torque.
        """
        if (Index.SYNC_LOSS_LIMIT, 0) not in self._store.od:
            return None
        limit = self._store.get_int(Index.SYNC_LOSS_LIMIT)
        period = self.period
        applying = self._power.torque_enabled or self._power.state is PowerState.QUICK_STOP_ACTIVE
        if limit == 0 or not applying or elapsed <= (limit + 0.5) * period:
            return None
        detail = detail_uint16(int(elapsed / period))
        return Fault(
            EmcyCode.COMMUNICATION,
            ErrorRegister.COMMUNICATION,
            manufacturer_bytes(ManufacturerCode.SYNC_LOSS, detail),
            brake=False,
        )

    # -- stops ------------------------------------------------------------------------------
    def _stop_for(self, state: PowerState) -> StopRamp | None:
        """The drive's own stop for ``state`` (started now if it is new), None for no torque."""
        if state is PowerState.QUICK_STOP_ACTIVE:
            deceleration = self._quick_stop_deceleration()
        elif state is PowerState.FAULT_REACTION_ACTIVE and self._reaction_brakes:
            deceleration = self._fault_deceleration()
        else:
            self._stop = None
            return None
        if deceleration is None:
            self._stop = None
            return None
        if self._stop is None or self._stop_state is not state:
            self._stop = StopRamp(self._axis.inertia, self._velocity, deceleration)
            self._stop_state = state
        return self._stop

    def _ramp(self, index: int) -> float:
        """A deceleration object [counts/s^2] in [rad/s^2]."""
        return self.scaling.counts_to_angular_acceleration(self._store.get_int(index))

    def _quick_stop_deceleration(self) -> float | None:
        """Deceleration [rad/s^2] of the quick stop 0x605A (inf: at the torque limit), None for
        option 0 (no braking)."""
        option = QuickStopOption(self._store.get_int(Index.QUICK_STOP_OPTION_CODE))
        if option is _Q.DISABLE_DRIVE_FUNCTION:
            return None
        if option in _SLOW_DOWN:
            return self._ramp(Index.PROFILE_DECELERATION)
        if option in _QUICK_STOP:
            return self._ramp(Index.QUICK_STOP_DECELERATION)
        return math.inf

    def _fault_deceleration(self) -> float | None:
        """Deceleration [rad/s^2] of the fault reaction 0x605E (inf: at the torque limit), None
        for option 0 (torque off)."""
        option = FaultReactionOption(self._store.get_int(Index.FAULT_REACTION_OPTION_CODE))
        if option is _F.DISABLE_DRIVE_FUNCTION:
            return None
        if option is _F.SLOW_DOWN_RAMP:
            return self._ramp(Index.PROFILE_DECELERATION)
        if option is _F.QUICK_STOP_RAMP:
            return self._ramp(Index.QUICK_STOP_DECELERATION)
        return math.inf

    def _settings(self) -> _Settings:
        """What the monitors need from the objects, worked out again only when one changed."""
        raw = tuple(self._store.get_many(_SETTING_KEYS))
        if raw != self._settings_raw:
            period = self.period
            window = units.milliseconds_to_seconds(
                self._store.get_int(Index.VELOCITY_THRESHOLD_TIME)
            )
            deceleration = self._fault_deceleration()
            if deceleration is not None:  # no faster than the torque limit 0x6072 allows
                limit = self.scaling.permille_to_max_torque(self._store.get_int(Index.MAX_TORQUE))
                deceleration = min(deceleration, max(limit, 1e-12) / self._axis.inertia)
            self._settings_cache = _Settings(
                window_cycles=max(1, math.ceil(window / period - 1e-9)),
                allowed=allowed_counts(self._store.get_int(Index.VELOCITY_THRESHOLD), window),
                fault_deceleration=deceleration,
                period=period,
            )
            self._settings_raw = raw
        return self._settings_cache

    def _track(self, position: int, settings: _Settings) -> None:
        """Keep the encoder positions of the window 0x6070."""
        self._motion.add(position, settings.window_cycles)

    def _speed(self, measured: float, settings: _Settings) -> float:
        """The velocity [rad/s] the drive's own stops and limits go by: the measured one,
        cross-checked against the encoder's count over the last cycles; where the encoder
        shows more speed than the measurement by more than a count (a tacho clipped at its
        ADC range, say), the encoder's."""
        moved, cycles = self._motion.speed()
        if cycles == 0:
            return measured
        count = self._radians_per_count / (cycles * settings.period)  # [rad/s]
        encoder = moved * count
        return encoder if abs(encoder) > abs(measured) + count else measured

    # -- feedback and monitors ----------------------------------------------------------------
    def _feedback(self, feedback: AxisFeedback) -> Fault | None:
        if not (math.isfinite(feedback.velocity) and math.isfinite(feedback.torque)):
            detail = manufacturer_bytes(ManufacturerCode.FEEDBACK_NOT_FINITE)
            return Fault(EmcyCode.SENSOR, ErrorRegister.MANUFACTURER, detail, brake=False)
        position = feedback.position_counts
        reported = units.saturate(position, DataType.INTEGER32)
        self._store.put(Index.POSITION_ACTUAL_VALUE, 0, reported)
        velocity = self.scaling.angular_velocity_to_counts(feedback.velocity, saturate=True)
        self._store.put(Index.VELOCITY_ACTUAL_VALUE, 0, velocity)
        torque = self.scaling.torque_to_permille(feedback.torque, saturate=True)
        self._store.put(Index.TORQUE_ACTUAL_VALUE, 0, torque)
        settings = self._settings()
        self._track(position, settings)
        self._velocity = self._speed(feedback.velocity, settings)
        state = self._power.state
        stop = self._stop
        if stop is not None and state is self._stop_state:
            standing = (
                stop.ramp_done
                and stop.cycles >= settings.window_cycles  # a whole window within the stop
                and abs(self._motion.moved()) <= settings.allowed
            )
            if standing and state is PowerState.QUICK_STOP_ACTIVE:
                option = QuickStopOption(self._store.get_int(Index.QUICK_STOP_OPTION_CODE))
                self._power.quick_stop_complete(option)
            elif standing and state is PowerState.FAULT_REACTION_ACTIVE:
                self._reaction_stopped = True
                self.remove_torque()
            return None
        if self._power.torque_enabled:
            return self._position_limits(position, settings)
        return None

    def _position_limits(self, position: int, settings: _Settings) -> Fault | None:
        """0x8612 moving outwards (the encoder moved more than the deadband 0x606F within
        0x6070, the measured velocity pointing the same way) when the braking distance at the
        fault reaction's deceleration reaches a limit, or beyond it."""
        moved = self._motion.moved()
        velocity = self._velocity
        if abs(moved) <= settings.allowed or moved * velocity <= 0.0:
            return None  # standing (whatever a tacho says), or the velocity disagrees
        deceleration = settings.fault_deceleration
        ahead = (  # none when coasting (no braking distance to keep)
            0.0
            if deceleration is None
            else braking_distance(velocity, deceleration, settings.period)
        )
        ahead_counts = ahead / self._radians_per_count
        if moved > 0:
            if position + ahead_counts < self._store.get_int(Index.SOFTWARE_POSITION_LIMIT, 2):
                return None
            which = ManufacturerCode.POSITION_ABOVE_MAX
        else:
            if position - ahead_counts > self._store.get_int(Index.SOFTWARE_POSITION_LIMIT, 1):
                return None
            which = ManufacturerCode.POSITION_BELOW_MIN
        detail = manufacturer_bytes(which, detail_int32(position))
        return Fault(EmcyCode.REFERENCE_LIMIT, ErrorRegister.DEVICE_PROFILE, detail)
