"""The identification experiments: each a trial (:class:`~hil.trial.spec.TrialSpec`) built
from a plant (or a trial file's plant, bus and controller), run like ``hil run`` (the bus
engine with an emulated drive, a real drive through the bus options, or the direct engine),
recorded to MCAP, and fitted from the recording: only from what the controller recorded
(position, velocity, the reference, the u_* forces), never from the emulated drive's truth.

========== ============================================================================
friction-  002 5.1: closed-loop runs at constant velocity over log-spaced velocities in both
map        directions and one run over the stroke (the friction over the position), fitted per
           direction with Table 5.1's model (:mod:`hil.identify.friction_map_fit`)
breakaway  002 5.2: at rest at several positions, open-loop force ramps up in each direction
           (feedback off during the ramp, :mod:`hil.identify.breakaway_fit`)
hysteresis 002 5.3 / appendix C: held at rest, then with the feedback off a triangle force
           below break-away (the presliding loop), fitted with Maxwell-slip elements, the
           LuGre sigma0 and 000's sinc x_s, A0
frf        002 4.2: a chirp added to the control output at constant velocity (S, PS, H =
           -PS/S); 002 6.3: held at rest, then with the feedback off a chirp below break-away
           (the presliding FRF)
rigid-body mass, viscous and Coulomb friction and offset from a position/force record
========== ============================================================================
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from hil.control.supervisor import tripped_on
from hil.identify.errors import IdentificationError
from hil.link.cyclic import StopSignal
from hil.trial.spec import TrialSpec, parse_trial

if TYPE_CHECKING:
    from hil.recording.reader import Recording, Table

__all__ = [
    "EXPERIMENTS",
    "Identified",
    "Setup",
    "experiment_trial",
]

EXPERIMENTS = ("friction-map", "breakaway", "hysteresis", "frf", "rigid-body")
DEFAULT_PLANT = "hapticmaster-z"
DEFAULT_STROKE = (-0.10, 0.15)
"""m: 002's measurement range on the HapticMaster (figure 5.2), the default stroke."""
DEFAULT_CONTROLLER: dict[str, Any] = {
    "kind": "hapticmaster-pd", "k": 3.16e5, "f_zero": 8.0, "f_pole": 500.0, "derivative": "tacho",
}  # fmt: skip
"""002's PD on the HapticMaster (the Table 7.1 trials' controller)."""
DEFAULT_VELOCITIES = tuple(float(v) for v in np.geomspace(1e-4, 0.2, 12))
"""m/s: the friction map's velocities, log-spaced from 1e-4 to 0.2 m/s."""
MAP_VELOCITY = 0.01
"""m/s: the friction over the position is measured at this velocity."""

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Setup:
    """Where an experiment runs: a plant preset (emulated), or a trial file's plant, bus,
    controller, seed and plant overrides (``base``), and the experiment's own settings
    (``options``: velocities, level, amplitude, ...)."""

    plant: str = DEFAULT_PLANT
    base: TrialSpec | None = None
    seed: int = 1
    overrides: Mapping[str, Any] | None = None
    options: Mapping[str, Any] = field(default_factory=dict)

    def stroke(self) -> tuple[float, float]:
        """The stroke [m] the experiment keeps to: the option, the trial's position limits
        (5 mm inside), or 002's measurement range."""
        given = self.options.get("stroke")
        if given is not None:
            return float(given[0]), float(given[1])
        if self.base is not None and self.base.position_limits is not None:
            low, high = self.base.position_limits
            return low + 5e-3, high - 5e-3
        return DEFAULT_STROKE


@dataclass
class Identified:
    """What an experiment identified: ``values`` and their 95 % ``intervals`` (half-widths,
    NaN where the fit gives none) by group and name, SI; ``residuals`` (relative to the
    force range unless named otherwise); ``sections`` for a compensator-parameter file;
    ``notes`` (one line each); ``plot`` draws the pictures into a folder."""

    experiment: str
    plant: str
    values: dict[str, dict[str, float]]
    intervals: dict[str, dict[str, float]]
    residuals: dict[str, float]
    sections: dict[str, Any]
    notes: list[str] = field(default_factory=list)
    plot: Callable[[Path, str], list[Path]] | None = None
    recordings: list[Path] = field(default_factory=list)


def _option(setup: Setup, key: str, default: Any) -> Any:
    value = setup.options.get(key)
    return default if value is None else value


def _base_trial(setup: Setup, name: str) -> dict[str, Any]:
    """The trial table every experiment starts from: the plant (or the base trial's plant and
    bus, position limits and ``[limits]``), its seed and overrides, the controller (the base
    trial's, else 002's PD on the HapticMaster; another plant needs a trial file for its
    controller)."""
    base = setup.base
    data: dict[str, Any] = {"name": name, "plant": setup.plant, "seed": setup.seed}
    controller = dict(DEFAULT_CONTROLLER)
    if base is not None:
        data["plant"] = base.plant
        controller = {"kind": base.controller_kind, **dict(base.controller)}
        if base.rate is not None:
            data["rate"] = base.rate
        if base.position_limits is not None:
            data["position_limits"] = list(base.position_limits)
        if base.limits:  # the machine's limits (a real drive must give some: no plant here)
            data["limits"] = dict(base.limits)
        data["pdo"] = base.pdo
        data["node_id"] = base.node_id
        if base.axis:
            data["axis"] = base.axis
    elif setup.plant != DEFAULT_PLANT and not setup.plant.startswith(DEFAULT_PLANT):
        raise IdentificationError(
            f"plant {setup.plant!r}", "a trial file (--trial) giving its controller: the "
            "default controller is 002's PD on the HapticMaster",
        )  # fmt: skip
    data["controller"] = controller
    if setup.overrides:
        data["plant_overrides"] = dict(setup.overrides)
    return data


def _with_base(setup: Setup, spec: TrialSpec) -> TrialSpec:
    """The experiment's trial with the base trial's bus and overrides, if any."""
    base = setup.base
    if base is None:
        return spec
    overrides = spec.plant_overrides or base.plant_overrides
    return replace(spec, bus=base.bus, plant_overrides=overrides)


def friction_map_trial(setup: Setup) -> dict[str, Any]:
    data = _base_trial(setup, "identify-friction-map")
    data["reference"] = {
        "kind": "constant-velocity",
        "velocities": list(_option(setup, "velocities", DEFAULT_VELOCITIES)),
        "stroke": list(setup.stroke()),
        "map_velocity": float(_option(setup, "map_velocity", MAP_VELOCITY)),
    }
    return data


SETTLE = 0.5
"""s: an experiment's rest before the feedback goes off (a ramp, the loop, the chirp)."""
FEEDBACK_BACK = 1.5
"""s: the rest after such a window, for the feedback's return (it fades in over 1 s)."""


def breakaway_trial(setup: Setup) -> dict[str, Any]:
    """Rests at ``positions`` (default 5 over the stroke's middle 80 %), in each a ramp up
    in the positive direction, one in the negative (feedback off during each window)."""
    from hil.reference.constant_velocity import position_holds

    low, high = setup.stroke()
    default = list(np.linspace(low + 0.1 * (high - low), high - 0.1 * (high - low), 5))
    positions = [float(p) for p in _option(setup, "positions", default)]
    level = float(_option(setup, "level", 60.0))
    rate = float(_option(setup, "ramp_rate", 20.0))
    window = level / rate + 0.5
    settle, back = SETTLE, FEEDBACK_BACK
    rest = settle + 2.0 * (window + back)
    _, starts = position_holds(positions, rest)
    ramp_starts: list[float] = []
    for s in starts:
        ramp_starts += [s + settle, s + settle + window + back]
    data = _base_trial(setup, "identify-breakaway")
    data["reference"] = {"kind": "positions", "positions": positions, "rest": rest}
    data["excitation"] = {
        "kind": "ramps", "starts": ramp_starts, "directions": [1, -1] * len(positions),
        "level": level, "rate": rate, "window": window, "stop_distance": RAMP_STOP_DISTANCE,
    }  # fmt: skip
    return data


RAMP_STOP_DISTANCE = 1e-3
"""m: a break-away ramp's force is cut once the axis has slid this far from where it began
(its ``free_travel``: the trial's default following-error limit allows for the slide and the
coast after it, :func:`hil.control.supervisor.default_limits`)."""


HYSTERESIS_FRACTION = 0.9
"""The presliding loop's force amplitude, as a fraction of the lower of the two break-away
forces measured at the loop's rest position just before (002 5.3 took its loop close to
break-away: +-40 N for 35-45 N)."""
HYSTERESIS_REST = 0.0
"""m: where the presliding loop is taken by default (the stroke's origin)."""
HYSTERESIS_WIPE_PERIOD = 0.25
"""s: a cycle of the decaying alternating force that may wipe out the friction's memory
before the loop (option ``wipe_cycles``, default 0: :class:`hil.control.excitation.PreslidingLoop`).
On the emulated HapticMaster 20 cycles ratchet the axis 0.12 mm (the fast swings meet the GMS's
rate dependence) and narrow the loop that follows: a wipe-out for an axis whose memory is not
known, not for one at rest in the virgin state."""


def hysteresis_rest(setup: Setup) -> float:
    """The loop's rest position [m]: the one ``positions`` option, else :data:`HYSTERESIS_REST`."""
    given = setup.options.get("positions")
    if given is None:
        return HYSTERESIS_REST
    if len(given) != 1:
        raise IdentificationError(
            f"--positions {','.join(f'{p:g}' for p in given)}",
            "one position for hysteresis: where its loop rests",
        )
    return float(given[0])


def hysteresis_probe_trial(setup: Setup) -> dict[str, Any]:
    """The break-away ramps, one each way, at the loop's rest position (the amplitude rule)."""
    probe = replace(setup, options={**setup.options, "positions": [hysteresis_rest(setup)]})
    return breakaway_trial(probe)


def hysteresis_trial(setup: Setup) -> dict[str, Any]:
    """The controller brings the axis to the loop's rest and holds it; then, with the feedback
    off, ``wipe_cycles`` (the option, default 0) of the decaying force of
    :data:`HYSTERESIS_WIPE_PERIOD` and a triangle force of ``amplitude`` [N] (the option;
    :func:`identify` sets :data:`HYSTERESIS_FRACTION` of the break-away measured there),
    3 cycles of 4 s; the feedback fades back in afterwards."""
    from hil.reference.constant_velocity import position_holds

    amplitude = float(_option(setup, "amplitude", 34.0))
    period, cycles = 4.0, 3
    wipe_cycles, wipe_period = int(_option(setup, "wipe_cycles", 0)), HYSTERESIS_WIPE_PERIOD
    settle, back = SETTLE, FEEDBACK_BACK
    rest = settle + wipe_cycles * wipe_period + cycles * period + back
    position = hysteresis_rest(setup)
    _, starts = position_holds([position], rest)
    data = _base_trial(setup, "identify-hysteresis")
    data["reference"] = {"kind": "positions", "positions": [position], "rest": rest}
    data["excitation"] = {
        "kind": "presliding", "amplitude": amplitude, "period": period, "cycles": cycles,
        "start": starts[0] + settle, "wipe_cycles": wipe_cycles, "wipe_period": wipe_period,
    }  # fmt: skip
    return data


FRF_PERIOD = 4.0
"""s: one chirp, 1e4 samples at 2500 Hz (002's 1e4-point FFT, 0.25 Hz resolution)."""


def frf_trial(setup: Setup) -> dict[str, Any]:
    """Closed loop: a run up over the stroke and one back at ``frf_velocity`` (0.02 m/s),
    with a log chirp 1-1000 Hz of ``amplitude`` (20 N) every 4 s added to the control."""
    low, high = setup.stroke()
    velocity = float(_option(setup, "frf_velocity", 0.02))
    data = _base_trial(setup, "identify-frf")
    reference = {"kind": "constant-velocity", "velocities": [velocity], "stroke": [low, high],
                 "measure_distance": high - low}  # fmt: skip
    from hil.reference.factory import build_reference

    params = {k: v for k, v in reference.items() if k != "kind"}
    duration = build_reference("constant-velocity", params, "frf").duration
    data["reference"] = reference
    data["excitation"] = {
        "kind": "chirp", "amplitude": float(_option(setup, "amplitude", 20.0)), "f_start": 1.0,
        "f_end": 1000.0, "period": FRF_PERIOD, "start": 0.0, "end": duration,
    }  # fmt: skip
    return data


def presliding_frf_trial(setup: Setup) -> dict[str, Any]:
    """Held at 0 m by the controller, then with the feedback off (as the hysteresis loop: an
    axis is not left to itself, a vertical one would fall) a log chirp 2-400 Hz of
    ``presliding_amplitude`` (10 N, well below break-away) every 4 s, 5 periods; the feedback
    fades back in afterwards."""
    duration = 5 * FRF_PERIOD
    settle, back = SETTLE, FEEDBACK_BACK
    data = _base_trial(setup, "identify-frf-presliding")
    data["reference"] = {"kind": "positions", "positions": [0.0],
                         "rest": settle + duration + back}  # fmt: skip
    data["excitation"] = {
        "kind": "chirp", "amplitude": float(_option(setup, "presliding_amplitude", 10.0)),
        "f_start": 2.0, "f_end": 400.0, "period": FRF_PERIOD, "start": settle,
        "end": settle + duration, "open_loop": True,
    }  # fmt: skip
    return data


RIGID_BODY_SINE = {"kind": "sine", "amplitude": 0.025, "peak_velocity": 0.2, "cycles": 6}
"""The default rigid-body motion under 002's PD: x = A (1 - cos(w t)), 6 cycles of 0.79 s
(1.3 Hz, far below the 50 Hz mode, so the whole 22 kg moves as one), 0.2 m/s at most (the
tacho reads to 0.28 m/s) and A w^2 = 1.6 m/s^2: an inertial force of 35 N beside 33 N of
Coulomb friction (002's reversal accelerates at 0.1 m/s^2: 2 N, and the mass came out at
9.5 kg from it)."""
INERTIA_SHARE_FLOOR = 0.2
"""Below this share of the force (RMS) the fitted m a is said to be poorly excited."""


def rigid_body_trial(setup: Setup) -> dict[str, Any]:
    """:data:`RIGID_BODY_SINE` within the stroke under 002's PD, or the base trial's
    reference (a CSV's path relative to the trial file, as ``hil run`` reads it)."""
    data = _base_trial(setup, "identify-rigid-body")
    base = setup.base
    if base is not None:
        data["reference"] = {"kind": base.reference_kind, **dict(base.reference)}
        path = data["reference"].get("path")
        if isinstance(path, str) and not Path(path).is_absolute() and base.source.endswith(".toml"):
            data["reference"]["path"] = str(Path(base.source).parent / path)
    else:
        data["reference"] = dict(RIGID_BODY_SINE)
        data["position_limits"] = list(setup.stroke())
    return data


TRIALS: dict[str, Callable[[Setup], dict[str, Any]]] = {
    "friction-map": friction_map_trial,
    "breakaway": breakaway_trial,
    "hysteresis": hysteresis_trial,
    "hysteresis-probe": hysteresis_probe_trial,
    "frf": frf_trial,
    "frf-presliding": presliding_frf_trial,
    "rigid-body": rigid_body_trial,
}


def experiment_trial(experiment: str, setup: Setup) -> TrialSpec:
    """The trial of ``experiment`` (one of :data:`TRIALS`) on ``setup``, checked."""
    data = TRIALS[experiment](setup)
    source = f"<hil identify {experiment}>"
    return _with_base(setup, parse_trial(data, source))


# -- the fits, from a recording's columns ------------------------------------------------------


@dataclass(frozen=True)
class Record:
    """The recorded columns the fits read (SI, one sample per cycle), the cycle rate [Hz],
    the controller's kind, the plant named in the recording, the position's resolution
    [m per count] as the drive reports it (:func:`encoder_resolution`; None when unknown) and
    the trial's excitation and reference kinds ("" when the recording does not say)."""

    t: FloatArray
    position: FloatArray
    velocity: FloatArray
    ref_velocity: FloatArray
    ref_acceleration: FloatArray
    error: FloatArray
    u_total: FloatArray
    u_sent: FloatArray
    u_extra: FloatArray
    rate: float
    controller: str
    plant: str
    path: Path
    resolution: float | None = None
    excitation: str = ""
    reference: str = ""
    excitation_params: Mapping[str, Any] = field(default_factory=dict)


def read_record(path: Path) -> Record:
    """The columns of a recording made by ``hil run`` or ``hil identify``.

    :raises IdentificationError: a recording without controller cycles.
    """
    from hil.recording.reader import read_recording

    return record_of(read_recording(path))


def record_of(rec: Recording) -> Record:
    """The columns the fits read of a recording already read (:func:`read_record`).

    :raises IdentificationError: a recording without controller cycles.
    """
    import json

    path = rec.path
    c = rec.cycles
    if len(c) < 2:
        raise IdentificationError(str(path), "a recording with controller cycles, got none")
    trial = rec.metadata.get("trial", {})
    resolved = json.loads(trial.get("resolved", "{}") or "{}")
    t = np.asarray(c["t"], dtype=float)
    rate = float(trial.get("rate_hz", 0.0) or 0.0) or 1.0 / float(np.median(np.diff(t)))
    sent = np.asarray(c["u_sent"], dtype=float)
    total = np.asarray(c["u_total"], dtype=float)
    sent = np.where(np.isfinite(sent), sent, total)
    return Record(
        t, np.asarray(c["position"], dtype=float), np.asarray(c["velocity"], dtype=float),
        np.asarray(c["ref_velocity"], dtype=float),
        np.asarray(c["ref_acceleration"], dtype=float), np.asarray(c["error"], dtype=float),
        total, sent, np.asarray(c["u_extra"], dtype=float), rate,
        str(resolved.get("controller_kind", "")),
        str(rec.metadata.get("plant", {}).get("preset", "")), path,
        encoder_resolution(rec.metadata.get("plant", {}))
        or resolution_from_frames(rec.frames, int(resolved.get("node_id", 1) or 1)),
        str(resolved.get("excitation_kind", "")), str(resolved.get("reference_kind", "")),
        dict(resolved.get("excitation", {}) or {}),
    )  # fmt: skip


def encoder_resolution(plant: Mapping[str, str]) -> float | None:
    """The position's resolution [m per count] of a recording's drive, as its link reads it
    (the encoder's counts per revolution, 0x608F, and the lead, 0x6092, through
    :class:`protocols.units.DriveScaling`): from the plant preset recorded in the metadata
    and its overrides of ``encoder.counts_per_rev`` / ``transmission.lead``; None for a
    recording without them (a real drive's)."""
    import json
    import tomllib

    from protocols.units import DriveScaling

    text = plant.get("preset_toml", "")
    if not text:
        return None
    axes = tomllib.loads(text).get("axes", {})
    name = plant.get("axis", "") or next(iter(axes), "")
    axis = axes.get(name, {})
    overrides = json.loads(plant.get("overrides", "") or "{}")
    counts = overrides.get("encoder.counts_per_rev", axis.get("encoder", {}).get("counts_per_rev"))
    lead = overrides.get("transmission.lead", axis.get("transmission", {}).get("lead"))
    if counts is None or lead is None:
        return None
    return DriveScaling(int(counts), 1.0, float(lead)).feedback_factors()[0]


def resolution_from_frames(frames: Table, node_id: int) -> float | None:
    """The position's resolution [m per count] the drive ``node_id`` gave its link by SDO in
    the recorded frames (0x608F, 0x6076, 0x6092 uploads: any drive's, a real one's too); None
    when the frames do not hold them (the direct engine records none)."""
    from hil.recording.pdo_decoder import FrameDecoder, scaling_from_sdo
    from hil.recording.schemas import CanFrame
    from protocols import codec

    if not len(frames):
        return None
    sdo_ids = {codec.cob_id(f, node_id) for f in (codec.Function.SDO_TX, codec.Function.SDO_RX)}
    decoder = FrameDecoder(node_id, {})
    for i in np.flatnonzero(np.isin(frames["id"], list(sdo_ids))):
        row = frames.row(int(i))
        decoder.frame(0, CanFrame(id=row["id"], dlc=row["dlc"], data=row["data"],
                                  direction=row["direction"]))  # fmt: skip
    scaling = scaling_from_sdo(decoder.sdo_values)
    return None if scaling is None else scaling.feedback_factors()[0]


def _relative(values: Mapping[str, float], intervals: Mapping[str, float]) -> str:
    return ", ".join(f"{k} {v:.4g} ± {intervals.get(k, math.nan):.2g}" for k, v in values.items())


def fit_friction_map_record(record: Record, plant: str) -> Identified:
    from hil.identify.friction_map_fit import fit_friction_map

    fit = fit_friction_map(
        record.t, record.position, record.u_sent, record.ref_velocity, record.ref_acceleration,
        commanded=record.u_total,
    )  # fmt: skip
    curve = {"positive": fit.positive.values, "negative": fit.negative.values}
    notes = []
    for sign, name in ((1, "positive"), (-1, "negative")):
        if fit.profiles[sign] is None:
            notes.append(f"{name}: no run over the stroke, the position dependence not corrected")

    def plot(folder: Path, fmt: str) -> list[Path]:
        from hil.identify.plots import plot_friction_map, plot_friction_position

        paths = [plot_friction_map(fit, folder / f"friction-map.{fmt}", fmt)]
        if any(p is not None for p in fit.profiles.values()):
            paths.append(plot_friction_position(fit, folder / f"friction-position.{fmt}", fmt))
        return paths

    return Identified(
        "friction-map", plant, curve,
        {"positive": fit.positive.intervals, "negative": fit.negative.intervals},
        {"positive": fit.positive.residual, "negative": fit.negative.residual,
         "positive_rms_n": fit.positive.rms, "negative_rms_n": fit.negative.rms},
        {"curve": {k: dict(v) for k, v in curve.items()}, "kinds": {"static": {}, "classic": {}}},
        notes, plot, [record.path],
    )  # fmt: skip


def fit_breakaway_record(record: Record, plant: str) -> Identified:
    from hil.identify.breakaway_fit import DEFAULT_THRESHOLD, fit_breakaway

    fit = fit_breakaway(record.t, record.position, record.u_sent, record.u_extra)
    for r in fit.ramps:
        if np.any(np.abs(record.u_total[r.first : r.end] - record.u_sent[r.first : r.end]) > 1e-6):
            raise IdentificationError(
                "break-away", f"clipped force in the ramp at t = {record.t[r.first]:.2f} s"
            )
    values = {k: {n: v for n, v in s.items() if n != "count"} for k, s in fit.statistics.items()}
    nan = {k: {n: math.nan for n in s} for k, s in values.items()}
    notes = [
        f"break-away: the applied force when the axis has moved {DEFAULT_THRESHOLD:g} m from "
        "where the ramp began",
        "ramps: " + ", ".join(f"{r.direction:+d} at {r.position * 1e3:.1f} mm: {r.force:.1f} N"
                              for r in fit.ramps),
    ]  # fmt: skip

    def plot(folder: Path, fmt: str) -> list[Path]:
        from hil.identify.plots import plot_breakaway

        path = folder / f"breakaway.{fmt}"
        return [plot_breakaway(record.position, record.u_sent, fit, path, fmt)]

    return Identified("breakaway", plant, values, nan, {}, {}, notes, plot, [record.path])


def _window(record: Record) -> slice:
    """The samples where the excitation acts (first to last non-zero u_extra)."""
    active = np.nonzero(record.u_extra != 0.0)[0]
    if not len(active):
        raise IdentificationError(
            str(record.path), "an excitation in the recording (u_extra), got none"
        )
    return slice(int(active[0]), int(active[-1]) + 1)


def _loop_window(record: Record) -> slice:
    """The presliding loop's samples: the excitation's, from where its loop starts (after the
    wipe-out, if the recording's excitation had one: its :attr:`PreslidingLoop.loop_start`)."""
    from hil.control.excitation import PreslidingLoop, build_excitation

    w = _window(record)
    params = record.excitation_params
    if not params.get("wipe_cycles"):
        return w
    loop = build_excitation("presliding", params, str(record.path))
    assert isinstance(loop, PreslidingLoop)
    first = int(np.searchsorted(record.t, loop.loop_start - 0.5 / record.rate))
    return slice(max(first, w.start), w.stop)


def fit_hysteresis_record(
    record: Record, plant: str, elements: int = 4, level: float | None = None
) -> Identified:
    """The presliding loop's fits, with the encoder's resolution when the recording gives it
    (quantisation-aware, :mod:`hil.identify.presliding_branches`). The file's GMS elements
    slip together at ``level`` [N] (the break-away measured at the loop's rest), else just
    above the loop's peak force: an element that does not slip in the loop is bounded only
    from below by it (:func:`_cap_saturation`).

    :raises IdentificationError: the loop slid beyond the break-away displacement, clipped
        force, or a fit's refusal.
    """
    from hil.identify.breakaway_fit import DEFAULT_THRESHOLD
    from hil.identify.presliding_fit import (
        HOLD,
        fit_lugre_loop,
        fit_maxwell_slip,
        fit_sinc,
        initial_stiffness,
        presliding_displacement,
        turning_points,
    )

    w = _loop_window(record)
    x = record.position[w] - record.position[w][0]
    f = record.u_sent[w]
    if np.any(np.abs(record.u_total[w] - f) > 1e-6):
        raise IdentificationError("hysteresis", "a force within the drive's limit (clipped)")
    slid = float(np.max(np.abs(x)))
    if slid > DEFAULT_THRESHOLD:
        raise IdentificationError(
            f"hysteresis ({record.path}): the axis moved {slid:.3g} m from rest",
            f"a presliding loop, below the {DEFAULT_THRESHOLD:g} m of break-away (gross "
            f"sliding at {float(np.max(np.abs(f))):.3g} N: lower --amplitude)",
        )  # fmt: skip
    q = record.resolution
    construction = fit_maxwell_slip(x, f, elements, "construction", quantisation=q)
    least = fit_maxwell_slip(x, f, elements, "least-squares", quantisation=q)
    loop_width = presliding_displacement(x, f, branch="loop", quantisation=q)
    values: dict[str, dict[str, float]] = {
        "maxwell_slip_construction": _elements(construction),
        "maxwell_slip_least_squares": _elements(least),
        "presliding": {"loop_width": loop_width,
                       "virgin_displacement": presliding_displacement(x, f, quantisation=q)},
    }  # fmt: skip
    residuals = {"maxwell_slip_construction": float(construction.residual),
                 "maxwell_slip_least_squares": float(least.residual)}  # fmt: skip
    notes = [
        "gms attraction C is not identified by a presliding loop: 002's 1e4 N/s is written",
        f"loop width: across the loop, reversal to reversal, at its force amplitude "
        f"{float(np.max(np.abs(f))):.3g} N",
    ]
    if q is not None:
        lugre = fit_lugre_loop(x, f, q)
        sigma0 = lugre.sigma0
        values["lugre"] = {"sigma0": sigma0, "level": lugre.level}
        residuals["lugre_loop"] = lugre.residual
        notes.append(
            f"encoder resolution {q:.4g} m: residuals are quantisation-aware; LuGre sigma0 from "
            "LuGre's presliding loop fitted to the reversal branches"
        )
    else:
        sigma0 = initial_stiffness(x, f)
        values["lugre"] = {"sigma0": sigma0}
    best = least if least.residual <= construction.residual else construction
    if best.lumped:
        notes.append(
            f"{best.lumped} elements saturate within one count: lumped into the first, its "
            f"stiffness only bounded below, k1 >= {best.stiffness_bound:.3g} N/m"
        )
    turns = turning_points(x)
    sinc_section: dict[str, float] = {}
    if turns.size > 3:
        a, b = int(turns[1]), int(turns[2])
        try:
            sinc = fit_sinc(x[a : b + 1] - x[a], f[a : b + 1], quantisation=q)
        except IdentificationError as err:
            notes.append(f"sinc: refused: {err}")
        else:
            values["sinc"] = {
                "amplitude": float(sinc.amplitude),
                "presliding_displacement": float(sinc.presliding_displacement),
            }
            residuals["sinc"] = float(sinc.residual)
            sinc_section = dict(values["sinc"])
            notes.append("sinc: 000's build-up fitted to the first reversal branch")
    intervals = {k: {n: math.nan for n in v} for k, v in values.items()}
    kinds: dict[str, Any] = {
        "gms": {"gms": {"stiffnesses": [float(k) for k in best.stiffnesses],
                        "saturation_forces": [float(s) for s in best.saturation_forces],
                        "attraction": 1.0e4}},
        "lugre": {"lugre": {"sigma0": float(sigma0)}},
    }  # fmt: skip
    if sinc_section:
        kinds["sinc"] = sinc_section
    notes.append(
        f"the file gets the {'least-squares' if best is least else 'construction'} fit "
        "(the smaller residual)"
    )

    def plot(folder: Path, fmt: str) -> list[Path]:
        from hil.identify.plots_fits import plot_hysteresis

        return [plot_hysteresis(x, f, [construction, least], folder / f"hysteresis.{fmt}", fmt)]

    result = Identified("hysteresis", plant, values, intervals, residuals, {"kinds": kinds},
                        notes, plot, [record.path])  # fmt: skip
    peak = float(np.max(np.abs(f)))
    if level is None or not math.isfinite(level):
        _cap_saturation(result, HOLD * peak, f"the loop's peak {peak:.3g} N (no break-away "
                        "measured; without --amplitude a probe measures it)")  # fmt: skip
        result.notes.append(
            "presliding displacement (reversal to gross sliding) not given: it needs the "
            "break-away at the loop's rest (without --amplitude a probe measures it)"
        )
    else:
        _cap_saturation(result, level, f"the break-away {level:.3g} N", both_ways=True)
        _presliding_regime(result, level)
    return result


def _presliding_regime(result: Identified, level: float) -> None:
    """The presliding displacement [m] (002 5.3, "the displacement in the presliding regime"):
    across a loop whose force reaches the break-away ``level`` [N] each way, from a reversal
    to where the last of the file's elements slips (Masing: twice the virgin curve's
    displacement at the level, 2 max W_i / k_i once the elements slip together at it). A loop
    below break-away does not slip its softest elements: they are one spring to it, so the
    figure is the identified model's, not a width measured at the level."""
    gms = result.sections["kinds"]["gms"]["gms"]
    k, w = gms["stiffnesses"], gms["saturation_forces"]
    # a compensator slips element i at W_i / sum W of the Stribeck curve: at the level
    scale = level / math.fsum(w)
    reach = scale * max(wi / ki for ki, wi in zip(k, w, strict=True))
    result.values["presliding"]["presliding_displacement"] = 2.0 * reach
    result.intervals["presliding"]["presliding_displacement"] = math.nan
    result.notes.append(
        f"presliding displacement {2.0 * reach:.3g} m: reversal to gross sliding across a "
        f"loop at the break-away {level:.3g} N, of the file's elements (002 5.3)"
    )


def _elements(fit: Any) -> dict[str, float]:
    out: dict[str, float] = {}
    for i, (k, s) in enumerate(zip(fit.stiffnesses, fit.saturation_forces, strict=True), 1):
        out[f"k{i}"] = float(k)
        out[f"W{i}"] = float(s)
    return out


def _longest_part(record: Record) -> slice:
    from hil.identify.friction_map_fit import constant_parts

    parts = constant_parts(record.t, record.ref_velocity, record.ref_acceleration)
    if not parts:
        raise IdentificationError(
            "frf", "a constant-velocity part in the recording (the closed-loop FRF is measured "
            "while sliding)",
        )  # fmt: skip
    i, j, _ = max(parts, key=lambda p: p[1] - p[0])
    return slice(i, j)


def fit_frf_record(record: Record, plant: str) -> Identified:
    """The closed-loop FRF (a chirp added to a closed loop) or the presliding FRF (a chirp with
    the feedback off: the excitation's ``open_loop``, or an open-loop controller)."""
    from hil.identify.frf_fit import (
        MAX_DELAY,
        closed_loop_plant,
        estimate_frf,
        fit_presliding_frf,
        resonances,
    )

    values: dict[str, dict[str, float]] = {}
    sections: dict[str, Any] = {}
    if record.controller == "open-loop" or record.excitation_params.get("open_loop") is True:
        w = _window(record)
        frf = estimate_frf(record.u_sent[w], record.position[w], record.rate)
        params = record.excitation_params
        band = None
        if "f_start" in params and "f_end" in params:
            band = (float(params["f_start"]), float(params["f_end"]))
        fit = fit_presliding_frf(frf, band=band, delay=None)
        values["presliding_frf"] = {"mass": fit.mass, "damping": fit.damping,
                                    "stiffness": fit.stiffness, "delay": fit.delay}  # fmt: skip
        residuals = {"presliding_frf": float(fit.residual)}
        sections = {"kinds": {"lugre": {"lugre": {"sigma0": float(fit.stiffness),
                                                  "sigma1": float(fit.damping)}}}}  # fmt: skip
        shown, model, title = frf, fit, "presliding FRF x / F (open loop, at rest)"
        notes = ["sigma1 is written as the fitted damping sigma1 + sigma2 (at rest the viscous "
                 "sigma2 v is part of it)",
                 f"over the chirp's band with the measurement's delay fitted: "
                 f"{fit.delay * 1e3:.3g} ms"]  # fmt: skip
        if not 1e-6 < fit.delay < MAX_DELAY - 1e-6:  # s: within 1 us of a bound
            notes.append(f"the fitted delay is at the search's bound (0-{MAX_DELAY * 1e3:g} "
                         "ms): the delay may lie beyond it, the damping with it")  # fmt: skip
    else:
        w = _longest_part(record)
        loop = closed_loop_plant(record.u_extra[w], record.u_sent[w], record.error[w], record.rate)
        peaks = resonances(loop.plant)
        values["resonances_hz"] = {f"f{i}": float(f) for i, f in enumerate(peaks, 1)}
        residuals = {}
        shown, model, title = loop.plant, None, "plant H = -PS/S (closed loop, sliding)"
        notes = [f"resonances: {', '.join(f'{f:.1f} Hz' for f in peaks) or 'none found'}"]
    intervals = {k: {n: math.nan for n in v} for k, v in values.items()}

    def plot(folder: Path, fmt: str) -> list[Path]:
        from hil.identify.plots_fits import plot_frf

        found = list(values.get("resonances_hz", {}).values())
        return [plot_frf(shown, folder / f"frf.{fmt}", fmt, resonances=found, model=model,
                         title=title)]  # fmt: skip

    return Identified("frf", plant, values, intervals, residuals, sections, notes, plot,
                      [record.path])  # fmt: skip


def fit_rigid_body_arrays(
    t: FloatArray, position: FloatArray, force: FloatArray, plant: str, source: Path
) -> Identified:
    from hil.identify.rigid_body_fit import fit_rigid_body

    fit = fit_rigid_body(t, position, force)
    names = ("mass", "viscous", "coulomb", "offset")
    values = {"rigid_body": {n: float(getattr(fit, n)) for n in names},
              "excitation": {"inertia_share": float(fit.inertia_share)}}  # fmt: skip
    half = {n: 0.5 * (getattr(fit, f"{n}_ci")[1] - getattr(fit, f"{n}_ci")[0]) for n in names}
    intervals = {"rigid_body": {n: float(v) for n, v in half.items()},
                 "excitation": {"inertia_share": math.nan}}  # fmt: skip

    def plot(folder: Path, fmt: str) -> list[Path]:
        from hil.identify.plots_fits import plot_rigid_body

        return [plot_rigid_body(t, position, force, fit, folder / f"rigid-body.{fmt}", fmt)]

    notes = ["rigid-body parameters are not compensator parameters: --out writes none"]
    if fit.inertia_share < INERTIA_SHARE_FLOOR:
        notes.append(
            f"the record hardly accelerates the body: m a is {fit.inertia_share:.0%} of the "
            f"force (RMS), so the mass takes up what the model leaves out (Stribeck friction, "
            f"modes) whatever its interval says; a record that accelerates it (the default "
            f"sine) measures it"
        )
    residual = {"rigid_body_rms_n": float(fit.residual)}
    return Identified("rigid-body", plant, values, intervals, residual, {}, notes, plot, [source])


RECORDED_AS: dict[str, tuple[str, str | None]] = {
    "friction-map": ("none", "constant-velocity"),
    "breakaway": ("ramps", None),
    "hysteresis": ("presliding", None),
    "frf": ("chirp", None),
}
"""The excitation kind and the reference kind (None: any) of a recording each experiment's fit
reads (rigid-body reads any record)."""


def check_record(experiment: str, record: Record) -> None:
    """Refuse a recording of another experiment (its trial's excitation or reference kind is
    not the one ``experiment`` runs); a recording that does not say is let through.

    :raises IdentificationError: naming the file, the kinds expected and those recorded.
    """
    if experiment not in RECORDED_AS or not record.excitation:
        return
    excitation, reference = RECORDED_AS[experiment]
    if record.excitation == excitation and reference in (None, record.reference):
        return
    wanted = "no excitation" if excitation == "none" else f"excitation {excitation!r}"
    if reference is not None:
        wanted += f" and reference {reference!r}"
    raise IdentificationError(
        str(record.path), f"a recording of the {experiment} experiment ({wanted}), got one with "
        f"excitation {record.excitation!r} and reference {record.reference!r}",
    )  # fmt: skip


def fit_record(experiment: str, record: Record, plant: str) -> Identified:
    """Fit ``experiment`` on a recording's columns (refused for another experiment's
    recording: :func:`check_record`)."""
    check_record(experiment, record)
    if experiment == "friction-map":
        return fit_friction_map_record(record, plant)
    if experiment == "breakaway":
        return fit_breakaway_record(record, plant)
    if experiment == "hysteresis":
        return _fit_hysteresis_with_probe(record, plant)
    if experiment == "frf":
        return fit_frf_record(record, plant)
    if experiment == "rigid-body":
        return fit_rigid_body_arrays(record.t, record.position, record.u_sent, plant, record.path)
    raise AssertionError(experiment)


# -- running ------------------------------------------------------------------------------------


def run_trial_recorded(
    spec: TrialSpec, output: Path | None, *, engine: str = "bus", overwrite: bool = False,
    bus_config: Any = None, stop: StopSignal | None = None,
) -> Path:  # fmt: skip
    """Run ``spec`` like ``hil run`` (``engine`` "bus": the emulated drive's process over CAN,
    or a real drive through ``bus_config``; "direct": in this process) and record it; returns
    the recording. ``stop`` ends it at a cycle boundary.

    :raises IdentificationError: the trial did not complete (it was stopped, it aborted, a
        drive faulted; the recording is kept): only a whole trial is fitted.
    """
    from hil.trial.direct import run_direct
    from hil.trial.prepare import prepare_trial
    from hil.trial.runner import execute_trial

    prepared = prepare_trial(spec, output=output, force=overwrite, bus_config=bus_config)
    if engine == "direct":
        result = run_direct(prepared, record=True, stop=stop).result
    else:
        result = execute_trial(prepared, stop=stop)
    if not result.outcome.completed:
        raise IdentificationError(
            f"{spec.name} ({result.output})", f"a completed run, got {result.outcome.describe()}"
        )
    return result.output


def identify(
    experiment: str, setup: Setup, *, engine: str = "bus", output: Path | None = None,
    overwrite: bool = False, bus_config: Any = None, stop: StopSignal | None = None,
) -> Identified:  # fmt: skip
    """Run ``experiment`` on ``setup``, record it and fit it. ``frf`` runs two trials, the
    closed-loop one (to ``output``) and the presliding one (beside it, ``-presliding``);
    ``hysteresis`` without an amplitude first measures the break-away at the loop's rest
    position (beside it, ``-breakaway``) and takes :data:`HYSTERESIS_FRACTION` of the lower.
    ``stop`` ends the trial running (and the identification: an error).

    :raises RecordingExistsError: ``output`` or a recording beside it exists (without
        ``overwrite``), before any trial runs.
    """
    if output is not None and not overwrite:
        from hil.recording.errors import RecordingExistsError

        beside = {"frf": presliding_beside, "hysteresis": probe_beside}.get(experiment)
        targets = [output]
        if beside and not (experiment == "hysteresis" and setup.options.get("amplitude")):
            targets.append(beside(output))
        for target in targets:
            if target.exists():
                raise RecordingExistsError(target, "exists")
    probe: Path | None = None
    level = math.nan
    if experiment == "hysteresis" and setup.options.get("amplitude") is None:
        setup, probe, level = _hysteresis_amplitude(
            setup, engine, output, overwrite, bus_config, stop
        )
    spec = experiment_trial(experiment, setup)
    try:
        path = run_trial_recorded(spec, output, engine=engine, overwrite=overwrite,
                                  bus_config=bus_config, stop=stop)  # fmt: skip
    except IdentificationError as err:
        if experiment != "hysteresis" or not tripped_on(err.expected, "following_error"):
            raise
        # the feedback is off over the wipe-out and the loop: a trip on the following error
        # is the axis sliding under the loop's force, not a limit to raise
        raise IdentificationError(
            err.what, f"{err.expected}: the axis slid under the loop's "
            f"{float(spec.excitation['amplitude']):.3g} N with the feedback off (a presliding "
            "loop stays below break-away: lower --amplitude)",
        ) from err  # fmt: skip
    record = read_record(path)
    if experiment == "hysteresis":  # the probe's break-away is the elements' level
        check_record(experiment, record)
        result = fit_hysteresis_record(record, spec.plant, level=level)
    else:
        result = fit_record(experiment, record, spec.plant)
    if probe is not None:
        result.notes.append(
            f"amplitude {setup.options['amplitude']:.3g} N: {HYSTERESIS_FRACTION:g} x the lower "
            f"break-away force at {hysteresis_rest(setup):g} m ({probe})"
        )
        result.recordings.append(probe)
    if experiment != "frf":
        return result
    presliding = experiment_trial("frf-presliding", setup)
    second = presliding_beside(path)
    path2 = run_trial_recorded(presliding, second, engine=engine, overwrite=overwrite,
                               bus_config=bus_config, stop=stop)  # fmt: skip
    try:
        second_fit = fit_record("frf", read_record(path2), spec.plant)
    except IdentificationError as err:  # the closed-loop FRF stands; say why this did not
        result.notes.append(f"presliding FRF ({path2}) refused: {err}")
        result.recordings.append(path2)
        return result
    return merge_results(result, second_fit)


def probe_beside(loop: Path) -> Path:
    """Where a presliding loop's break-away probe is recorded: beside it, ``-breakaway``."""
    return loop.with_name(f"{loop.stem}-breakaway{loop.suffix}")


def presliding_beside(closed_loop: Path) -> Path:
    """Where the presliding FRF of an ``frf`` identification is recorded: beside the
    closed-loop one, ``-presliding``."""
    return closed_loop.with_name(f"{closed_loop.stem}-presliding{closed_loop.suffix}")


def _probe_forces(path: Path) -> list[float]:
    """The break-away forces [N, absolute] of a probe's recording, each ramp's.

    :raises IdentificationError: naming the file, if it is no break-away recording.
    """
    from hil.identify.breakaway_fit import fit_breakaway

    record = read_record(path)
    check_record("breakaway", record)
    try:
        fit = fit_breakaway(record.t, record.position, record.u_sent, record.u_extra)
    except IdentificationError as err:
        raise IdentificationError(f"{path}: {err.what}", err.expected) from None
    return [abs(r.force) for r in fit.ramps]


def _fit_hysteresis_with_probe(record: Record, plant: str) -> Identified:
    """A recorded loop's fits, its elements' level the break-away of the probe recorded
    beside it (:func:`probe_beside`, as :func:`identify` writes it), if there is one."""
    probe = probe_beside(record.path)
    if not probe.is_file():
        return fit_hysteresis_record(record, plant)
    level = float(np.mean(_probe_forces(probe)))
    result = fit_hysteresis_record(record, plant, level=level)
    result.notes.append(f"the break-away {level:.3g} N: the probe's recording beside it ({probe})")
    result.recordings.append(probe)
    return result


def _hysteresis_amplitude(
    setup: Setup, engine: str, output: Path | None, overwrite: bool, bus_config: Any,
    stop: StopSignal | None,
) -> tuple[Setup, Path, float]:  # fmt: skip
    """The setup with the loop's amplitude by the rule of :data:`HYSTERESIS_FRACTION`, the
    break-away probe's recording and its mean break-away force [N]."""
    spec = experiment_trial("hysteresis-probe", setup)
    target = None if output is None else probe_beside(output)
    path = run_trial_recorded(spec, target, engine=engine, overwrite=overwrite,
                              bus_config=bus_config, stop=stop)  # fmt: skip
    forces = _probe_forces(path)
    amplitude = HYSTERESIS_FRACTION * min(forces)
    mean = float(np.mean(forces))
    return replace(setup, options={**setup.options, "amplitude": amplitude}), path, mean


def _cap_saturation(
    result: Identified, level: float, what: str, *, both_ways: bool = False
) -> None:
    """A loop below break-away bounds the last element's saturation force only from below;
    the file's elements are made to slip together at ``level`` [N] (``what`` it is, for the
    note; sum W = level, the last element taking what is left), if the fit put them above
    it, or (``both_ways``: ``level`` is a measured break-away) below it: a last element that
    saturates at the loop's top (the construction's) is then raised, which leaves the loop
    unchanged. (A compensator's GMS slips element i at W_i / sum W of the Stribeck curve: an
    element left at hundreds of newtons takes most of the presliding and spoils it.)"""
    gms = result.sections.get("kinds", {}).get("gms", {}).get("gms")
    if gms is None or not math.isfinite(level):
        return
    w = list(gms["saturation_forces"])
    rest = level - math.fsum(w[:-1])
    total = math.fsum(w)
    if (total > level or (both_ways and total < level)) and rest > 0.0:
        where = (
            "beyond the loop (it does not slip in it)"
            if total > level
            else "short of it (the elements slipped together below it)"
        )
        result.notes.append(
            f"gms: the last element's W {w[-1]:.3g} N is {where}: set to {rest:.3g} N so "
            f"that all slip at {what}"
        )
        w[-1] = rest
        gms["saturation_forces"] = w


def merge_results(first: Identified, second: Identified) -> Identified:
    """Two fits of one experiment as one result (values, residuals, sections, pictures)."""
    from hil.identify.params_file import merge_parameters

    plots = [p for p in (first.plot, second.plot) if p is not None]

    def plot(folder: Path, fmt: str) -> list[Path]:
        out: list[Path] = []
        for i, draw in enumerate(plots):
            sub = folder if i == 0 else folder / "presliding"
            out += draw(sub, fmt)
        return out

    return Identified(
        first.experiment, first.plant, {**first.values, **second.values},
        {**first.intervals, **second.intervals}, {**first.residuals, **second.residuals},
        merge_parameters(first.sections, second.sections), first.notes + second.notes, plot,
        first.recordings + second.recordings,
    )  # fmt: skip
