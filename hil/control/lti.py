"""A SISO discrete-time transfer function stepped in plain Python floats.

The continuous transfer function num(s)/den(s) is discretized with the bilinear (Tustin)
transform (the substitution below, in numpy polynomial arithmetic; the tests check it against
:func:`scipy.signal.cont2discrete`), optionally prewarped so that the discrete
frequency response equals the continuous one exactly at ``prewarp_hz``:

    s = (2 / h') (z - 1) / (z + 1),   h' = h                                (plain Tustin)
                                      h' = 2 tan(w0 h / 2) / w0,  w0 = 2 pi prewarp_hz

(prewarped Tustin is plain Tustin with the sample time h'). The discrete filter
b(z^-1)/a(z^-1), a[0] = 1, runs in direct form II transposed:

    y = b0 u + s1,   s_i = b_i u - a_i y + s_(i+1)   (s_(n+1) = 0)

Tustin maps s = 0 to z = 1 and s = infinity to z = -1, so the static gain and the gain at
infinite frequency of C(s) are the discrete gains at z = 1 and at the Nyquist frequency.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from kernel.errors import ConfigError
from kernel.params import check_number

_OWNER = "DiscreteLTI"


def check_sample_time(owner: str, h: object) -> float:
    """``h`` [s] as a finite float > 0, or :class:`ConfigError` ``(owner, "h", ...)``."""
    return check_number(owner, "h", h, "s", above=0.0)


def check_frequency(owner: str, key: str, value: object, h: float) -> float:
    """A frequency [Hz] strictly between 0 and the Nyquist frequency 1 / (2 h)."""
    return check_number(owner, key, value, "Hz", above=0.0, below=0.5 / h)


def tustin_sample_time(h: float, prewarp_hz: float | None) -> float:
    """h' [s]: the sample time for which plain Tustin equals Tustin prewarped at ``prewarp_hz``."""
    if prewarp_hz is None:
        return h
    w0 = 2.0 * math.pi * prewarp_hz
    return 2.0 * math.tan(0.5 * w0 * h) / w0


def _poly(owner: str, key: str, coeffs: Sequence[float]) -> list[float]:
    values = [check_number(owner, key, c, "") for c in coeffs]
    while values and values[0] == 0.0:
        values.pop(0)
    return values


def tustin(
    num: Sequence[float], den: Sequence[float], h: float, prewarp_hz: float | None = None
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Discrete (b, a) in powers of z^-1, a[0] = 1, of num(s)/den(s) by (prewarped) Tustin.

    Both have len(den) coefficients (b is padded with zeros at the front in z, i.e. the filter
    is written in z^-1 of order n = deg den).
    """
    h = check_sample_time(_OWNER, h)
    if prewarp_hz is not None:
        prewarp_hz = check_frequency(_OWNER, "prewarp_hz", prewarp_hz, h)
    n_ = _poly(_OWNER, "num", num)
    d_ = _poly(_OWNER, "den", den)
    if not d_:
        raise ConfigError(_OWNER, "den", "a polynomial in s that is not zero")
    if len(n_) > len(d_):
        raise ConfigError(
            _OWNER, "num", f"degree <= that of den ({len(d_) - 1}) (a proper transfer function)"
        )
    if not n_ or all(v == 0.0 for v in n_):
        return (0.0,), (1.0,)  # the zero transfer function
    if len(d_) == 1:  # a static gain: nothing to discretize
        return (n_[0] / d_[0],), (1.0,)
    b, a = _bilinear(n_, d_, 2.0 / tustin_sample_time(h, prewarp_hz))
    return tuple(v / a[0] for v in b), tuple(v / a[0] for v in a)


def _bilinear(num: list[float], den: list[float], c: float) -> tuple[list[float], list[float]]:
    """num(s)/den(s) at s = c (z - 1)/(z + 1), both multiplied by (z + 1)^n (n = deg den):
    polynomials in z of degree n, highest power first (coefficient k of a polynomial of degree
    m becomes c^k (z - 1)^k (z + 1)^(n - k))."""
    n = len(den) - 1
    minus, plus = np.array([1.0, -1.0]), np.array([1.0, 1.0])

    def substitute(coeffs: list[float]) -> list[float]:
        out = np.zeros(n + 1)
        for k, value in enumerate(reversed(coeffs)):  # value multiplies s^k
            out += value * c**k * np.polymul(_power(minus, k), _power(plus, n - k))
        return [float(v) for v in out]

    return substitute(num), substitute(den)


def _power(p: NDArray[np.float64], k: int) -> NDArray[np.float64]:
    """The polynomial ``p`` to the power ``k``, highest power first."""
    out = np.array([1.0])
    for _ in range(k):
        out = np.asarray(np.polymul(out, p), dtype=np.float64)
    return out


def frequency_response(
    b: Sequence[float], a: Sequence[float], h: float, freq_hz: ArrayLike
) -> NDArray[np.complex128]:
    """b(z^-1)/a(z^-1) at z = exp(j 2 pi f h) for the frequencies ``freq_hz`` [Hz]."""
    f = np.asarray(freq_hz, dtype=float)
    zinv = np.exp(-2j * np.pi * f * h)
    num = np.polyval(np.asarray(b, dtype=float)[::-1], zinv)
    den = np.polyval(np.asarray(a, dtype=float)[::-1], zinv)
    return np.asarray(num / den, dtype=np.complex128)


class DiscreteLTI:
    """A SISO transfer function num(s)/den(s) discretized by (prewarped) Tustin at sample time
    ``h`` [s] and stepped once per sample.

    :param num: numerator coefficients in s, highest power first (as :mod:`scipy.signal`).
    :param den: denominator coefficients in s, highest power first; deg num <= deg den.
    :param h: sample time [s] (> 0).
    :param prewarp_hz: frequency [Hz] (0 < f < 1 / (2 h)) at which the discrete response equals
        the continuous one exactly; None for plain Tustin.

    The units of the output are those of the transfer function times those of the input.
    """

    __slots__ = ("_a", "_b", "_b0", "_n", "_s", "a", "b", "den", "h", "num", "prewarp_hz")

    def __init__(
        self,
        num: Sequence[float],
        den: Sequence[float],
        h: float,
        prewarp_hz: float | None = None,
    ) -> None:
        b, a = tustin(num, den, h, prewarp_hz)
        self.num: tuple[float, ...] = tuple(float(v) for v in num)
        self.den: tuple[float, ...] = tuple(float(v) for v in den)
        self.prewarp_hz = None if prewarp_hz is None else float(prewarp_hz)
        self._init(b, a, float(h))

    @classmethod
    def from_coefficients(cls, b: Sequence[float], a: Sequence[float], h: float) -> DiscreteLTI:
        """A filter from discrete coefficients in powers of z^-1 (a[0] != 0); the shorter of b and a
        is padded with zeros."""
        h = check_sample_time(_OWNER, h)
        bb = [check_number(_OWNER, "b", v, "") for v in b]
        aa = [check_number(_OWNER, "a", v, "") for v in a]
        if not aa or aa[0] == 0.0:
            raise ConfigError(_OWNER, "a", "coefficients with a[0] != 0")
        if not bb:
            bb = [0.0]
        n = max(len(aa), len(bb))
        bb += [0.0] * (n - len(bb))
        aa += [0.0] * (n - len(aa))
        self = cls.__new__(cls)
        self.num = ()
        self.den = ()
        self.prewarp_hz = None
        self._init(tuple(v / aa[0] for v in bb), tuple(v / aa[0] for v in aa), h)
        return self

    def _init(self, b: tuple[float, ...], a: tuple[float, ...], h: float) -> None:
        self.b = b
        self.a = a
        self.h = h
        self._b0 = b[0]
        self._n = len(a) - 1
        # (b_i, a_i) for i = 1..n, for the state update
        self._b = list(b[1:])
        self._a = list(a[1:])
        self._s = [0.0] * self._n

    @property
    def order(self) -> int:
        """Number of states (the degree of den)."""
        return self._n

    @property
    def dc_gain(self) -> float:
        """b(1)/a(1), the static gain (inf at a pole at z = 1)."""
        den = math.fsum(self.a)
        num = math.fsum(self.b)
        if den == 0.0:
            return math.copysign(math.inf, num) if num != 0.0 else math.nan
        return num / den

    @property
    def nyquist_gain(self) -> float:
        """b(-1)/a(-1), the gain at the Nyquist frequency (= C(s -> inf) for Tustin)."""
        sign = [(-1.0) ** i for i in range(len(self.a))]
        den = math.fsum(s * v for s, v in zip(sign, self.a, strict=True))
        num = math.fsum(s * v for s, v in zip(sign, self.b, strict=True))
        if den == 0.0:
            return math.copysign(math.inf, num) if num != 0.0 else math.nan
        return num / den

    def frequency_response(self, freq_hz: ArrayLike) -> NDArray[np.complex128]:
        """The discrete response at z = exp(j 2 pi f h) for ``freq_hz`` [Hz]."""
        return frequency_response(self.b, self.a, self.h, freq_hz)

    def step(self, u: float) -> float:
        """Advance one sample with input ``u``; return the output of this sample."""
        s = self._s
        n = self._n
        if n == 0:
            return self._b0 * u
        y = self._b0 * u + s[0]
        b = self._b
        a = self._a
        last = n - 1
        for i in range(last):
            s[i] = b[i] * u - a[i] * y + s[i + 1]
        s[last] = b[last] * u - a[last] * y
        return y

    def reset(self) -> None:
        """Zero the state (the filter's response to a zero input history)."""
        for i in range(self._n):
            self._s[i] = 0.0

    def state(self) -> tuple[float, ...]:
        """The direct-form-II-transposed state, for recording."""
        return tuple(self._s)


class ClampedIntegrator:
    """Tustin integrator with clamping anti-windup, shared by the PID and the HapticMaster
    controller: i_k = clip(carry + c x_k, +-limit), carry = c x_k + i_k, where c = gain h'/2
    (h' the Tustin sample time [s], gain [1/s])."""

    __slots__ = ("_carry", "c", "limit", "value")

    def __init__(self, c: float, limit: float) -> None:
        self.c = c
        self.limit = limit
        self._carry = 0.0
        self.value = 0.0

    def step(self, x: float) -> float:
        """Integrate one sample of ``x``; return the (clamped) integral."""
        cx = self.c * x
        i = self._carry + cx
        lim = self.limit
        if i > lim:
            i = lim
        elif i < -lim:
            i = -lim
        self._carry = cx + i
        self.value = i
        return i

    def reset(self) -> None:
        self._carry = 0.0
        self.value = 0.0
