"""Build a feedback controller from a kind and a parameter table (a trial file's controller).

kind               required keys                          optional keys (default)
=================  =====================================  =====================================
pd                 kp [N/m], kd [N s/m],                  prewarp_hz (none)
                   derivative_filter_hz [Hz]
pid                kp, ki [N/(m s)], kd,                  integral_limit [N] (inf),
                   derivative_filter_hz                   prewarp_hz (none)
hapticmaster-pd    k [N/m]                                f_zero (8 Hz), f_pole (500 Hz),
                                                          prewarp_hz (none), derivative
                                                          ("position" or "tacho")
hapticmaster-pid   k [N/m]                                f_zero (8 Hz), f_pole (500 Hz),
                                                          f_int (5 Hz), integral_limit (inf),
                                                          prewarp_hz (none), derivative
pid-bandwidth      bandwidth_hz [Hz], mass [kg]           viscous (0 N s/m), damping (0.7),
                   (the nominal plant m x'' + b x' = u)   derivative_filter_hz (10 bandwidths,
                                                          at most 0.4 / h), integral_limit (inf)
open-loop          (none)                                 (none): no feedback, C = 0
=================  =====================================  =====================================
=======
The kinds and their keys are listed in :data:`hil.kinds.CONTROLLERS` (and by ``hil presets``).

``pid-bandwidth`` is a PID designed for the nominal plant by :func:`hil.control.design.
pid_for_bandwidth` (poles m (s + w)(s^2 + 2 damping w s + w^2), w such that the discrete closed
loop's -3 dB bandwidth is ``bandwidth_hz``): 000 states the bandwidth, not the gains.

Keys with a value in the source documents (002's frequencies) are optional; gains are required
(002's k is not in N/m: see :mod:`hil.control.hapticmaster`). Ranges: kp, k > 0; ki, kd >= 0;
integral_limit > 0 (inf allowed); a pid's amplifier_gain [N/V] > 0 (its gains are then in
volts per metre, 001's: the force is the gain times the controller's voltage); every frequency
in (0, 1 / (2 h)) Hz. Unknown keys, missing keys, wrong types and out-of-range values raise
:class:`~kernel.errors.ConfigError` naming ``source``, the key and the allowed range.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from hil.control.base import FeedbackController
from hil.control.design import pid_for_bandwidth
from hil.control.hapticmaster import HapticMasterController
from hil.control.open_loop import OpenLoop
from hil.control.pid import PD, PID
from hil.control.rigid_body import RigidBody
from hil.kinds import CONTROLLERS, kind_names
from kernel.errors import ConfigError
from kernel.params import check_keys, check_number, with_source

KINDS = kind_names(CONTROLLERS)

_KEYS: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "pd": (("kp", "kd", "derivative_filter_hz"), ("prewarp_hz",)),
    "pid": (
        ("kp", "ki", "kd", "derivative_filter_hz"),
        ("integral_limit", "prewarp_hz", "amplifier_gain"),
    ),
    "hapticmaster-pd": (("k",), ("f_zero", "f_pole", "prewarp_hz", "derivative")),
    "hapticmaster-pid": (
        ("k",),
        ("f_zero", "f_pole", "f_int", "integral_limit", "prewarp_hz", "derivative"),
    ),
    "open-loop": ((), ()),
    "pid-bandwidth": (
        ("bandwidth_hz", "mass"),
        ("viscous", "damping", "derivative_filter_hz", "integral_limit"),
    ),
}
_OWNERS = ("PD", "PID", "HapticMasterController", "DiscreteLTI", "RigidBody", "pid_for_bandwidth")


def _amplifier_gain(source: str, v: Mapping[str, float]) -> float:
    """A PID's ``amplifier_gain`` [N/V] (> 0, finite): its gains are then in volts (kp
    [V/m], ki [V/(m s)], kd [V s/m], 001's), the force the gain times the voltage; 1 without."""
    gain = v.get("amplifier_gain", 1.0)
    if not 0.0 < gain < math.inf:
        raise ConfigError(source, "amplifier_gain", f"a gain in N/V > 0 and finite, got {gain!r}")
    return gain


def build_controller(
    kind: str, params: Mapping[str, object], h: float, source: str = "<controller>"
) -> FeedbackController:
    """The feedback controller of ``kind`` with ``params`` at sample time ``h`` [s].

    :param kind: one of :data:`KINDS`.
    :param params: the kind's keys (:data:`hil.kinds.CONTROLLERS`; numbers).
    :param h: control cycle [s] (> 0).
    :param source: where ``params`` came from (a file name), used in error messages.
    """
    if kind not in _KEYS:
        raise ConfigError(source, "kind", f"one of {', '.join(KINDS)}, got {kind!r}")
    required, optional = _KEYS[kind]
    check_keys(source, kind, params, required, optional)
    params = dict(params)
    derivative = params.pop("derivative", "position")
    if derivative not in HapticMasterController.DERIVATIVES:
        choices = " or ".join(repr(d) for d in HapticMasterController.DERIVATIVES)
        raise ConfigError(source, "derivative", f"{choices}, got {derivative!r}")
    v = {key: check_number(source, key, value, "", allow_inf=True) for key, value in params.items()}
    prewarp = v.get("prewarp_hz")
    try:
        if kind == "open-loop":
            return OpenLoop(h)
        if kind == "pd":
            return PD(v["kp"], v["kd"], v["derivative_filter_hz"], h=h, prewarp_hz=prewarp)
        if kind == "pid-bandwidth":
            plant = RigidBody(v["mass"], v.get("viscous", 0.0))
            gains = pid_for_bandwidth(
                plant, v["bandwidth_hz"], h, zeta=v.get("damping", 0.7),
                derivative_filter_hz=v.get("derivative_filter_hz"),
            )  # fmt: skip
            return gains.controller(h, v.get("integral_limit", math.inf))
        if kind == "pid":
            gain = _amplifier_gain(source, v)
            return PID(
                gain * v["kp"],
                gain * v["ki"],
                gain * v["kd"],
                v["derivative_filter_hz"],
                v.get("integral_limit", math.inf),
                h=h,
                prewarp_hz=prewarp,
            )
        return HapticMasterController(
            v["k"],
            v.get("f_zero", 8.0),
            v.get("f_pole", 500.0),
            v.get("f_int", 5.0),
            h=h,
            integral=kind == "hapticmaster-pid",
            integral_limit=v.get("integral_limit", math.inf),
            prewarp_hz=prewarp,
            derivative=str(derivative),
        )
    except ConfigError as err:
        if err.source in _OWNERS:
            raise with_source(err, source) from err
        raise
