"""The emulated lead-screw axis: mechanics, friction truth, actuator and sensors, stepped per cycle.

One drive cycle of nominal length T is split into ``substeps`` sub-steps of h = T / substeps. The
linear chain (rotor, optional screw, load) is advanced exactly over each sub-step
(:mod:`drive_emulator.mechanics`); the motor force (saturated, with ripple at the current angle)
and the friction force are held over the sub-step. Friction is coupled explicitly: its state is
advanced with the displacement of the sub-step just taken, and the resulting force acts during the
next one. That is stable while the friction's tangent stiffness k and the mass m it acts on keep
h sqrt(k/m) well below 2 (:func:`explicit_coupling_margin` checks the preset at build time).

A new torque command takes effect ``latency`` seconds into the cycle (the sub-step that contains
that instant is split exactly); the sub-steps before that instant apply the torque already in
force, and :meth:`LeadScrewAxis.prepare` runs them ahead, before the command is known. Sensors
are sampled at the cycle end shifted by a seeded jitter, by first-order extrapolation of the
true state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from drive_emulator.actuator import TorqueRipple, saturate
from drive_emulator.axis import AxisFeedback
from drive_emulator.mechanics import Discretization, MassChain, discretize
from drive_emulator.params import AxisParams
from drive_emulator.sensors import NoiseSource, Tacho, encoder_counts, linear_scale
from drive_emulator.truth import FrictionTruth, build_friction_truth
from kernel.errors import ConfigError
from protocols.truth import AxisTruth

TWO_PI = 2.0 * math.pi


def build_chain(params: AxisParams) -> tuple[MassChain, int]:
    """The mass chain of an axis and the index of the mass friction acts on."""
    tr = params.transmission
    r2 = tr.radius**2
    rotor = params.motor.rotor_inertia / r2
    screw = tr.screw_inertia / r2
    motor_damping = params.motor.viscous / r2
    if tr.torsion_stiffness > 0.0:
        chain = MassChain(
            masses=(rotor, screw, tr.load_mass),
            couplings=(tr.torsion_stiffness / r2, tr.coupling_stiffness),
            coupling_damping=(tr.torsion_damping / r2, tr.coupling_damping),
            ground_damping=(motor_damping, 0.0, tr.load_viscous),
        )
        screw_index = 1
    else:
        chain = MassChain(
            masses=(rotor + screw, tr.load_mass),
            couplings=(tr.coupling_stiffness,),
            coupling_damping=(tr.coupling_damping,),
            ground_damping=(motor_damping, tr.load_viscous),
        )
        screw_index = 0
    site = screw_index if params.friction.site == "screw" else chain.size - 1
    return chain, site


def explicit_coupling_margin(stiffness: float, damping: float, mass: float, h: float) -> float:
    """h * (largest eigenvalue magnitude) of a friction spring-damper on a mass: the explicit
    coupling is comfortably stable below 0.5 (and unstable from 2)."""
    omega = math.sqrt(stiffness / mass)
    return h * max(omega, damping / mass)


@dataclass(frozen=True)
class _Cycle:
    """One cycle length's sub-steps: (discretization, after latency) and the same flattened
    into coefficient tuples for the unrolled two-mass loop."""

    period: float
    schedule: tuple[tuple[Discretization, bool], ...]
    flat: tuple[tuple[tuple[float, ...], float, bool], ...]
    leading: int
    """Sub-steps before the latency instant (they apply the torque of the last cycle)."""


class LeadScrewAxis:
    """A lead-screw axis implementing :class:`drive_emulator.axis.EmulatedAxis`.

    ``seed`` makes every flaw repeat exactly (tacho noise, jitter, friction variation).
    """

    unrolled = True
    """Two-mass chains take the unrolled loop (False: the generic one, same arithmetic)."""

    def __init__(self, params: AxisParams, seed: int = 0) -> None:
        self.params = params
        self.chain, self.friction_site = build_chain(params)
        self.radius = params.transmission.radius
        self.period = 1.0 / params.cycle_rate
        self.substeps = params.timing.substeps
        self.h = self.period / self.substeps
        self._cycles: dict[float, _Cycle] = {}
        self._cycle = self._cycle_for(self.period)
        self._scale = 1.0
        self.friction: FrictionTruth = build_friction_truth(params.friction, seed)
        margin = explicit_coupling_margin(
            self.friction.max_stiffness,
            self.friction.max_damping,
            self.chain.masses[self.friction_site],
            self.h,
        )
        if margin > 0.5:
            raise ConfigError(
                params.name,
                "timing.substeps",
                f"{self.substeps} sub-steps leave the friction coupling near instability "
                f"(h*omega = {margin:.2f}); expected at least "
                f"{math.ceil(self.substeps * margin / 0.5)}",
            )
        self._ripple = TorqueRipple(params.ripple)
        self._noise = NoiseSource(seed)
        self._jitter_noise = NoiseSource(seed + 1_000_003)
        self._tacho = Tacho(params.tacho, self._noise) if params.tacho is not None else None
        n = self.chain.size
        self._n = n
        self._state = [0.0] * (2 * n)
        self._time = 0.0
        self._cycle_index = -1  # the cycle that ended at _time (-1: none yet)
        self._command = 0.0  # N m, takes effect after latency
        self._active = 0.0  # N m, currently applied (saturated, before ripple)
        self._friction_force = 0.0
        self._applied_force = 0.0
        self._counts = 0
        self._feedback = AxisFeedback(0, 0.0, 0.0, linear_scale(0.0, params.encoder))
        self._last_counts = 0
        self._tacho_offset: float | None = None  # the drive's estimate of the tacho offset [rad/s]
        self._prepared_cycle: _Cycle | None = None  # the cycle prepare() began
        self._prepared_steps = 0  # its sub-steps already advanced
        self._prepared_truth: AxisTruth | None = None  # the truth at that cycle's start

    # -- EmulatedAxis ----------------------------------------------------------------------
    @property
    def counts_per_rev(self) -> int:
        return self.params.encoder.counts_per_rev

    @property
    def lead(self) -> float:
        return self.params.transmission.lead

    @property
    def rated_torque(self) -> float:
        return self.params.motor.rated_torque

    @property
    def max_torque(self) -> float:
        return self.params.motor.max_torque

    @property
    def inertia(self) -> float:
        return self.chain.total_mass * self.radius**2

    def command_torque(self, torque: float) -> None:
        self._command = float(torque)

    def advance(self, period: float | None = None) -> None:
        """Advance one cycle of ``period`` [s] (default the preset's). Another period than the
        preset's gets as many sub-steps as keep them no longer than the preset's. After
        :meth:`prepare` the cycle goes on from the prepared sub-steps with the period they were
        prepared for (a new period then applies from the next cycle)."""
        cycle, done = self._prepared_cycle, self._prepared_steps
        if cycle is None:
            cycle = self._cycle
            if period is not None and period != cycle.period:
                cycle = self._cycle = self._cycle_for(period)
            self._begin_cycle()
        else:
            self._prepared_cycle, self._prepared_steps, self._prepared_truth = None, 0, None
            if period is not None and period != cycle.period:
                self._cycle = self._cycle_for(period)
        new = saturate(self._command, self.params.motor)
        self._run_substeps(cycle, done, len(cycle.flat), new)
        self._active = new
        self._time += cycle.period
        self._cycle_index += 1
        self._sample(cycle.period)

    def prepare(self, period: float | None = None) -> None:
        """Advance the sub-steps of the coming cycle (of ``period`` [s], default the last
        one's) that precede the command latency now.

        They apply the torque already in force, so they need not wait for the next command:
        a drive node runs them once it has answered a SYNC, outside the SYNC-to-feedback
        time. The next :meth:`advance` goes on from there (with this period, whatever it is
        given); :meth:`truth` meanwhile still reports the end of the last cycle. Idempotent;
        nothing to do without latency."""
        if self._prepared_cycle is not None:
            return
        cycle = self._cycle
        if period is not None and period != cycle.period:
            cycle = self._cycle = self._cycle_for(period)
        if cycle.leading == 0:
            return
        self._prepared_truth = self.truth()
        self._begin_cycle()
        self._run_substeps(cycle, 0, cycle.leading, self._active)
        self._prepared_cycle, self._prepared_steps = cycle, cycle.leading

    def _begin_cycle(self) -> None:
        # The position profile changes over millimetres; the axis moves < 0.1 mm per cycle, so
        # the scale is taken once per cycle at its start.
        self._scale = self.friction.scale_at(self._state[self.friction_site])

    def _run_substeps(self, cycle: _Cycle, first: int, stop: int, new: float) -> None:
        """Sub-steps ``first`` to ``stop`` of ``cycle``; those after the latency apply ``new``
        [N m], the others the torque applied so far."""
        old = self._active
        if first >= stop:
            return
        if self._n == 2 and self.unrolled:
            self._cycle_two_mass(cycle.flat[first:stop], old, new)
        else:
            for d, after_latency in cycle.schedule[first:stop]:
                self._substep(d, new if after_latency else old)

    def feedback(self) -> AxisFeedback:
        return self._feedback

    def truth(self) -> AxisTruth:
        if self._prepared_truth is not None:  # the cycle's start, with the command since
            return replace(self._prepared_truth, commanded_torque=self._command)
        s, n = self._state, self._n
        return AxisTruth(
            cycle=self._cycle_index,
            t=self._time,
            motor_position=s[0],
            motor_velocity=s[n],
            load_position=s[n - 1],
            load_velocity=s[2 * n - 1],
            friction_force=self._friction_force,
            applied_force=self._applied_force,
            commanded_torque=self._command,
        )

    def place(self, position: float = 0.0, velocity: float = 0.0) -> None:
        """Put every body at ``position`` [m] moving at ``velocity`` [m/s], friction virgin."""
        n = self._n
        self._unprepare()
        self._state = [position] * n + [velocity] * n
        self.friction.reset()
        self._friction_force = 0.0
        self._last_counts = encoder_counts(position / self.radius, self.params.encoder)

    def set_state(self, positions: list[float], velocities: list[float]) -> None:
        """Set each body's position [m] and velocity [m/s] (rotor first, load last); friction
        keeps its state."""
        if len(positions) != self._n or len(velocities) != self._n:
            raise ValueError(f"expected {self._n} positions and {self._n} velocities")
        if self._prepared_cycle is not None:
            raise RuntimeError("set_state after prepare: the friction has moved on; advance first")
        self._state = [float(x) for x in positions] + [float(v) for v in velocities]

    def _unprepare(self) -> None:
        """Forget a prepared cycle start (the state is being set anew)."""
        self._prepared_cycle, self._prepared_steps, self._prepared_truth = None, 0, None

    # -- internals ---------------------------------------------------------------------------
    def _cycle_for(self, period: float) -> _Cycle:
        """The sub-step schedule of a cycle of ``period`` [s] (cached): sub-steps no longer than
        the preset's h, each flagged True once the new command applies; the sub-step holding the
        latency instant is split there."""
        cached = self._cycles.get(period)
        if cached is not None:
            return cached
        if not (math.isfinite(period) and period > 0.0):
            raise ValueError(f"cycle period must be > 0 s, got {period!r}")
        substeps = max(1, math.ceil(period / self.h - 1e-9))
        h = period / substeps
        step = discretize(self.chain, h)
        latency = min(self.params.timing.latency, period)
        whole = min(int(latency / h + 1e-9), substeps)
        rest = latency - whole * h
        steps: list[tuple[Discretization, bool]] = [(step, False)] * whole
        if rest > 1e-9 * h and whole < substeps:
            steps += [
                (discretize(self.chain, rest), False),
                (discretize(self.chain, h - rest), True),
            ]
            whole += 1
        steps += [(step, True)] * (substeps - whole)
        flat = tuple(
            (
                tuple(v for row in d.ad for v in row) + tuple(v for row in d.bd for v in row),
                d.h,
                late,
            )
            for d, late in steps
        )
        leading = sum(1 for _, late in steps if not late)
        cycle = _Cycle(period, tuple(steps), flat, leading)
        self._cycles[period] = cycle
        return cycle

    def _cycle_two_mass(
        self, steps: tuple[tuple[tuple[float, ...], float, bool], ...], old: float, new: float
    ) -> None:
        """Sub-steps of a two-mass chain, unrolled, with locals only: the hot path of the
        HapticMaster and ball-screw presets (same arithmetic as :meth:`_substep`)."""
        x0, x1, v0, v1 = self._state
        friction = self._friction_force
        model_step = self.friction.model.step
        scale = self._scale
        inv_r = 1.0 / self.radius
        ripple = self._ripple.apply if self._ripple.enabled else None
        on_load = self.friction_site == 1
        applied = 0.0
        for coeffs, h, after_latency in steps:
            (a00, a01, a02, a03, a10, a11, a12, a13, a20, a21, a22, a23, a30, a31, a32, a33,
             b00, b01, b10, b11, b20, b21, b30, b31) = coeffs  # fmt: skip
            torque = new if after_latency else old
            if ripple is not None:
                torque = ripple(torque, x0 * inv_r)
            applied = torque * inv_r
            if on_load:
                f0, f1 = applied, -friction
            else:
                f0, f1 = applied - friction, 0.0
            n0 = a00 * x0 + a01 * x1 + a02 * v0 + a03 * v1 + b00 * f0 + b01 * f1
            n1 = a10 * x0 + a11 * x1 + a12 * v0 + a13 * v1 + b10 * f0 + b11 * f1
            v0, v1 = (
                a20 * x0 + a21 * x1 + a22 * v0 + a23 * v1 + b20 * f0 + b21 * f1,
                a30 * x0 + a31 * x1 + a32 * v0 + a33 * v1 + b30 * f0 + b31 * f1,
            )
            velocity = (n1 - x1) / h if on_load else (n0 - x0) / h
            x0, x1 = n0, n1
            friction = scale * model_step(velocity, h)
        self._state = [x0, x1, v0, v1]
        self._friction_force = friction
        self._applied_force = applied

    def _substep(self, d: Discretization, torque: float) -> None:
        """One sub-step: motor force (ripple at the present angle) and the friction force of the
        previous sub-step held over d.h; then friction advanced with this sub-step's motion."""
        s = self._state
        site = self.friction_site
        applied = self._ripple.apply(torque, s[0] / self.radius) / self.radius
        self._applied_force = applied
        friction = self._friction_force
        forces = [0.0] * self._n
        forces[0] = applied
        forces[site] -= friction
        new = [
            sum(ai * x for ai, x in zip(arow, s, strict=True))
            + sum(bi * f for bi, f in zip(brow, forces, strict=True))
            for arow, brow in zip(d.ad, d.bd, strict=True)
        ]
        velocity = (new[site] - s[site]) / d.h
        self._state = new
        self._friction_force = self._scale * self.friction.model.step(velocity, d.h)

    def _sample(self, period: float) -> None:
        """Sensor readings at the end of a cycle of ``period`` [s]."""
        s, n = self._state, self._n
        jitter = self.params.timing.jitter
        dt = 0.0
        if jitter > 0.0:
            dt = max(-3.0 * jitter, min(3.0 * jitter, jitter * self._jitter_noise.normal()))
        motor_x = s[0] + s[n] * dt
        angle = motor_x / self.radius
        counts = encoder_counts(angle, self.params.encoder)
        omega_true = s[n] / self.radius
        encoder_velocity = (counts - self._last_counts) * TWO_PI / self.counts_per_rev / period
        if self._tacho is not None and self.params.velocity_source == "tacho":
            tacho = self._tacho.velocity(omega_true, angle)
            tau = self._tacho.params.offset_time_constant
            if tau > 0.0:
                # the drive's offset estimate: tacho minus encoder velocity, low-pass filtered
                # (started from the first difference), removed from what it reports
                difference = tacho - encoder_velocity
                if self._tacho_offset is None:
                    self._tacho_offset = difference
                else:
                    self._tacho_offset += (difference - self._tacho_offset) * min(1.0, period / tau)
                tacho -= self._tacho_offset
            velocity = tacho
        else:
            velocity = encoder_velocity
        self._last_counts = counts
        load = linear_scale(s[n - 1] + s[2 * n - 1] * dt, self.params.encoder)
        self._feedback = AxisFeedback(counts, velocity, self._active, load)
