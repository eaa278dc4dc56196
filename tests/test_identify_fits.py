"""The identification fits recover the parameters of synthetic records made by known models: the
bench's own GMS and LuGre models (presliding), 000's sinc build-up, discretised plants in open
and closed loop (FRFs), a rigid body with Coulomb and viscous friction and measurement noise."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from matplotlib import image
from numpy.typing import NDArray
from scipy import signal

from friction.gms import GMSFriction
from friction.lugre import LuGreFriction
from friction.sinc import sinc_shape
from friction.stribeck import StribeckCurve, StribeckParams
from hil.identify.errors import IdentificationError
from hil.identify.frf_fit import (
    Frf,
    closed_loop_plant,
    estimate_frf,
    fit_presliding_frf,
    resonances,
)
from hil.identify.plots_fits import plot_frf, plot_hysteresis, plot_rigid_body
from hil.identify.presliding_fit import (
    SincFit,
    fit_lugre_loop,
    fit_maxwell_slip,
    fit_sinc,
    initial_stiffness,
    presliding_displacement,
)
from hil.identify.rigid_body_fit import fit_rigid_body, read_record_csv

Array = NDArray[np.float64]
RATE = 2500.0  # Hz, the HapticMaster's loop rate (002)
DT = 1.0 / RATE
# 002 Tables 5.1 and 6.1: the emulated HapticMaster's friction
CURVE = StribeckCurve(
    StribeckParams(33.0, 43.0, 150.0, 0.0025, 0.7), StribeckParams(32.3, 42.0, 140.0, 0.003, 0.8)
)
K = (1.1e7, 9.1e5, 2.0e5, 5.0e4)  # N/m
W = (14.65, 9.28, 11.03, 4.19)  # N (alpha_i = W_i / sum W)
LOOP_SPEED = 2e-5  # m/s, quasi-static presliding
AMPLITUDE = 1.0e-4  # m, past every element's saturation (largest d_i = 9.1e-5 m)


def _loop(model: Any, amplitude: float, speed: float, step: float) -> tuple[Array, Array]:
    """Displacement 0 -> +A -> -A -> +A at constant speed and the model's force along it."""

    def leg(a: float, b: float) -> Array:
        return np.linspace(a, b, round(abs(b - a) / step) + 1)[1:]

    x = np.concatenate([[0.0], leg(0.0, amplitude), leg(amplitude, -amplitude)])
    x = np.concatenate([x, leg(-amplitude, amplitude)])
    f = [0.0]
    for a, b in zip(x[:-1].tolist(), x[1:].tolist(), strict=True):
        f.append(model.step(math.copysign(speed, b - a), abs(b - a) / speed))
    return x, np.asarray(f)


@pytest.fixture(scope="module")
def gms_loop() -> tuple[Array, Array, Array]:
    """The bench's GMS model (4 elements of 002 Table 6.1) along a presliding loop, with
    0.05 N force noise; also the noise-free force."""
    model = GMSFriction.from_saturation_forces(CURVE, K, W, 1.0e4)
    x, f = _loop(model, AMPLITUDE, LOOP_SPEED, 2e-8)
    noisy = f + np.random.default_rng(11).normal(0.0, 0.05, f.size)
    return x, noisy, f


def _true_saturation() -> list[float]:
    """W_i the truth saturates at: alpha_i g(v) on the positive side at the loop's speed."""
    g = CURVE.g(LOOP_SPEED)
    return [w / sum(W) * g for w in W]


def test_construction_recovers_the_elements_and_the_loop(gms_loop: tuple[Array, ...]) -> None:
    x, f, _ = gms_loop
    fit = fit_maxwell_slip(x, f, 4, "construction")
    assert fit.method == "construction"
    assert fit.residual < 0.05  # within 5 % of the loop's force range
    assert fit.force_range == pytest.approx(float(np.ptp(f)))
    assert fit.stiffnesses == pytest.approx(K, rel=0.05)
    assert fit.saturation_forces == pytest.approx(_true_saturation(), rel=0.05)
    # the negative direction's virgin curve gives the same elements
    mirrored = fit_maxwell_slip(-x, -f, 4, "construction")
    assert mirrored.direction == -1.0
    assert mirrored.stiffnesses == pytest.approx(fit.stiffnesses, rel=1e-6)


def test_least_squares_reproduces_the_loop_and_the_total_stiffness(
    gms_loop: tuple[Array, ...],
) -> None:
    x, f, clean = gms_loop
    fit = fit_maxwell_slip(x, f, 4, "least-squares")
    assert fit.method == "least-squares"
    assert fit.residual < 0.05
    assert fit.total_stiffness == pytest.approx(sum(K), rel=0.03)
    assert math.fsum(fit.saturation_forces) == pytest.approx(sum(_true_saturation()), rel=0.03)
    rms = float(np.sqrt(np.mean((fit.forces(x) - clean) ** 2)))
    assert rms < 0.02 * float(np.ptp(clean))


def test_initial_stiffness_recovers_lugre_sigma0_and_gms_total_stiffness(
    gms_loop: tuple[Array, ...],
) -> None:
    sigma0 = 1.3e6  # N/m, 002 section 6.3
    x, f = _loop(LuGreFriction(CURVE, sigma0, 0.0), 1.5e-4, LOOP_SPEED, 2e-8)
    assert initial_stiffness(x, f) == pytest.approx(sigma0, rel=0.02)
    xg, fg, _ = gms_loop
    assert initial_stiffness(xg, fg) == pytest.approx(sum(K), rel=0.02)


def test_presliding_displacement_matches_the_piecewise_linear_virgin_curve(
    gms_loop: tuple[Array, ...],
) -> None:
    x, _, clean = gms_loop
    w = _true_saturation()
    # the analytic virgin curve sum min(k_i x, W_i) at the loop's end, and its 95 % crossing
    grid = np.linspace(0.0, AMPLITUDE, 200001)
    virgin = np.minimum(np.outer(grid, K), w).sum(axis=1)
    expected = float(grid[np.argmax(virgin >= 0.95 * virgin[-1])])
    assert presliding_displacement(x, clean) == pytest.approx(expected, rel=0.01)
    # Masing: the reversal curve is the virgin curve doubled
    reversal = presliding_displacement(x, clean, branch="reversal")
    assert reversal == pytest.approx(2.0 * expected, rel=0.02)


def test_fit_sinc_recovers_a0_and_xs() -> None:
    a0, xs = 33.0, 1.5e-4
    d = np.linspace(0.0, 2.0e-4, 800)
    u = a0 * (2.0 * np.array([sinc_shape(v, xs) for v in d]) - 1.0)
    noisy = u + np.random.default_rng(5).normal(0.0, 0.3, d.size)
    fit = fit_sinc(d, noisy)
    assert fit.amplitude == pytest.approx(a0, rel=0.01)
    assert fit.presliding_displacement == pytest.approx(xs, rel=0.02)
    assert fit.residual < 0.01
    backwards = fit_sinc(-d + 0.3, -noisy)  # a reversal to negative motion, from x = 0.3 m
    assert backwards.amplitude == pytest.approx(fit.amplitude, rel=1e-6)


def _msd(m: float, c: float, k: float) -> tuple[Array, Array]:
    """1/(m s^2 + c s + k) discretised with a zero-order hold at RATE."""
    b, a, _ = signal.cont2discrete(([1.0], [m, c, k]), DT, method="zoh")
    return np.ravel(b), np.ravel(a)


def test_estimate_frf_recovers_the_resonance_and_the_magnitude() -> None:
    m, fn, zeta = 2.0, 50.0, 0.05
    k = m * (2.0 * math.pi * fn) ** 2
    b, a = _msd(m, 2.0 * zeta * math.sqrt(k * m), k)
    rng = np.random.default_rng(7)
    force = rng.normal(0.0, 1.0, int(40 * RATE))
    position = signal.lfilter(b, a, force) + rng.normal(0.0, 2e-8, force.size)
    frf = estimate_frf(force, position, RATE)
    assert frf.frequency[1] - frf.frequency[0] == pytest.approx(0.25)  # 1e4 points at 2500 Hz
    found = resonances(frf)
    assert len(found) == 1
    # the mass-line-relative peak of a mode sits at fn / sqrt(1 - 2 zeta^2): within the resolution
    assert found[0] == pytest.approx(fn / math.sqrt(1.0 - 2.0 * zeta**2), abs=0.25)
    _, truth = signal.freqz(b, a, worN=frf.frequency, fs=RATE)
    good = frf.coherence >= 0.98
    assert np.count_nonzero(good) > 1000  # up to about 250 Hz
    error_db = 20.0 * np.log10(np.abs(frf.response[good] / truth[good]))
    assert np.abs(error_db).max() < 1.0


def _two_mass_loop(seconds: float) -> tuple[Array, Array, Array, Array, Array]:
    """A PD loop around a two-mass plant (002 figure 4.3's z axis: 13 kg motor side, 9 kg load,
    a 50 Hz mode, force on and position of the motor side), simulated sample by sample:
    e = r - y (r = 0), u = C e + w, y = H u, with 0.1 µm noise on the measured position.
    Returns w, u, e, the frequency grid and the plant's true (discrete) FRF on it."""
    m1, m2, fr, zeta = 13.0, 9.0, 50.0, 0.05
    k = (2.0 * math.pi * fr) ** 2 * m1 * m2 / (m1 + m2)
    c = 2.0 * zeta * math.sqrt(k * m1 * m2 / (m1 + m2))
    a_c = np.array(
        [
            [0, 1, 0, 0],
            [-k / m1, -c / m1, k / m1, c / m1],
            [0, 0, 0, 1],
            [k / m2, c / m2, -k / m2, -c / m2],
        ],
        dtype=float,
    )
    b_c = np.array([[0.0], [1.0 / m1], [0.0], [0.0]])
    c_c = np.array([[1.0, 0.0, 0.0, 0.0]])
    ad, bd, cd, dd, _ = signal.cont2discrete((a_c, b_c, c_c, np.zeros((1, 1))), DT, method="zoh")
    kp, kd = 8.0e4, 1.5e3  # PD: about 10 Hz bandwidth on 22 kg
    rng = np.random.default_rng(3)
    n = int(seconds * RATE)
    w = rng.normal(0.0, 20.0, n)
    noise = rng.normal(0.0, 3e-8, n)
    u = np.empty(n)
    e = np.empty(n)
    x = np.zeros(4)
    bd1 = bd[:, 0]
    e_prev = 0.0
    for i in range(n):
        ei = -(x[0] + noise[i])
        ui = kp * ei + kd * (ei - e_prev) / DT + w[i]
        e[i], u[i], e_prev = ei, ui, ei
        x = ad @ x + bd1 * ui
    num, den = signal.ss2tf(ad, bd, cd, dd)
    frequency = np.arange(1, 5001) * RATE / 10000
    _, truth = signal.freqz(num[0], den, worN=frequency, fs=RATE)
    return w, u, e, frequency, truth


def test_closed_loop_plant_recovers_the_plant_and_its_resonance() -> None:
    w, u, e, frequency, truth = _two_mass_loop(24.0)
    loop = closed_loop_plant(w, u, e, RATE)
    assert np.allclose(loop.plant.frequency, frequency)
    found = resonances(loop.plant)
    assert len(found) == 1 and found[0] == pytest.approx(50.0, abs=2.0), found
    away = ((frequency > 3.0) & (frequency < 30.0)) | ((frequency > 70.0) & (frequency < 300.0))
    good = away & (loop.plant.coherence >= 0.95)
    assert np.count_nonzero(good) > 0.8 * np.count_nonzero(away)
    error = np.abs(loop.plant.response[good] / truth[good] - 1.0)  # magnitude and phase
    assert np.median(error) < 0.02 and np.percentile(error, 95) < 0.05
    sign = np.median((loop.plant.response[good] / truth[good]).real)
    assert sign == pytest.approx(1.0, abs=0.02)  # H = +PS/S would give -1
    # the controller's output alone plus w gives the same plant
    alone = closed_loop_plant(w, u - w, e, RATE, u_includes_excitation=False)
    assert np.allclose(alone.plant.response, loop.plant.response)


def test_fit_presliding_frf_recovers_mass_damping_and_stiffness() -> None:
    m, c, k = 2.5, 4000.0, 1.3e6  # kg, N s/m (sigma1 + sigma2), N/m (sigma0): 002 section 6.3
    b, a = _msd(m, c, k)
    rng = np.random.default_rng(9)
    force = rng.normal(0.0, 1.0, int(24 * RATE))
    position = signal.lfilter(b, a, force) + rng.normal(0.0, 1e-10, force.size)
    frf = estimate_frf(force, position, RATE)
    fit = fit_presliding_frf(frf, band=(1.0, 300.0), delay=DT / 2)  # the hold's half sample
    assert fit.mass == pytest.approx(m, rel=0.02)
    assert fit.damping == pytest.approx(c, rel=0.02)
    assert fit.stiffness == pytest.approx(k, rel=0.02)
    assert fit.residual < 0.05
    fixed = fit_presliding_frf(frf, band=(1.0, 300.0), mass=m, delay=DT / 2)
    assert fixed.mass == m
    assert fixed.damping == pytest.approx(c, rel=0.02)
    assert fixed.stiffness == pytest.approx(k, rel=0.02)


def test_fit_presliding_frf_fits_the_measurement_delay() -> None:
    """A drive that applies the force two cycles late (and holds it, half a cycle more): the
    fitted delay is those 2.5 cycles and m, c, k are the plant's; left in, the delay reads as
    damping (more than a fifth off here)."""
    m, c, k = 2.5, 4000.0, 1.3e6
    b, a = _msd(m, c, k)
    rng = np.random.default_rng(11)
    force = rng.normal(0.0, 1.0, int(24 * RATE))
    late = np.concatenate([np.zeros(2), force[:-2]])
    position = signal.lfilter(b, a, late) + rng.normal(0.0, 1e-10, force.size)
    frf = estimate_frf(force, position, RATE)
    fit = fit_presliding_frf(frf, band=(1.0, 300.0), delay=None)
    assert fit.delay == pytest.approx(2.5 * DT, rel=0.02)
    assert fit.mass == pytest.approx(m, rel=0.04)  # the hold's droop (-2.4 % at 300 Hz) in it
    assert fit.damping == pytest.approx(c, rel=0.02)
    assert fit.stiffness == pytest.approx(k, rel=0.02)
    ignored = fit_presliding_frf(frf, band=(1.0, 300.0))
    assert abs(ignored.damping / c - 1.0) > 0.2
    more = 0.37e-3  # s: 2.5 cycles and this lie between the search grid's points (50 us apart)
    late = np.exp(-2j * np.pi * frf.frequency * more)
    shifted = Frf(frf.frequency, frf.response * late, frf.coherence)
    refined = fit_presliding_frf(shifted, band=(1.0, 300.0), delay=None)
    assert refined.delay == pytest.approx(fit.delay + more, abs=1e-6)
    assert refined.damping == pytest.approx(fit.damping, rel=0.005)
    band = (shifted.frequency >= 1.0) & (shifted.frequency <= 300.0)
    ratio = refined.measured_response(shifted.frequency[band]) / shifted.response[band]
    assert np.allclose(ratio, 1.0, atol=0.05)  # the model drawn over the measurement, delayed


MASS, VISCOUS, COULOMB, OFFSET = 22.0, 150.0, 33.0, 2.0  # kg, N s/m, N, N
COUNT = 0.0102 / 2000  # m, the HapticMaster's encoder count (002): quantised position


def _rigid_record(seconds: float = 10.0) -> tuple[Array, Array, Array]:
    """A multi-sine motion in both directions, its exact inverse-dynamics force plus 0.5 N
    noise, its position quantised to encoder counts."""
    t = np.arange(int(seconds * RATE)) * DT
    parts = ((0.02, 0.5, 0.0), (0.005, 2.3, 0.4), (0.002, 5.1, 1.0))  # m, Hz, rad
    q = sum(amp * np.sin(2 * math.pi * f * t + ph) for amp, f, ph in parts)
    v = sum(amp * 2 * math.pi * f * np.cos(2 * math.pi * f * t + ph) for amp, f, ph in parts)
    a = sum(
        -amp * (2 * math.pi * f) ** 2 * np.sin(2 * math.pi * f * t + ph) for amp, f, ph in parts
    )
    force = MASS * a + VISCOUS * v + COULOMB * np.sign(v) + OFFSET
    force = force + np.random.default_rng(3).normal(0.0, 0.5, t.size)
    return t, np.round(q / COUNT) * COUNT, force


def test_rigid_body_recovers_mass_viscous_and_coulomb() -> None:
    t, q, force = _rigid_record()
    fit = fit_rigid_body(t, q, force)
    assert fit.mass == pytest.approx(MASS, rel=0.02)
    assert fit.viscous == pytest.approx(VISCOUS, rel=0.02)
    assert fit.coulomb == pytest.approx(COULOMB, rel=0.02)
    assert fit.offset == pytest.approx(OFFSET, abs=0.2)
    assert fit.cutoff == pytest.approx(0.05 * RATE)
    assert fit.decimate == 8
    for value, (lo, hi), std in (
        (fit.mass, fit.mass_ci, fit.mass_std),
        (fit.coulomb, fit.coulomb_ci, fit.coulomb_std),
    ):
        assert lo < value < hi and std > 0.0
    assert max(fit.relative_std().values()) < 0.05
    assert 0.0 < fit.residual < 5.0
    assert fit.samples_used > 1000


def test_rigid_body_refuses_a_mass_or_damping_no_body_has() -> None:
    """A record whose force does not follow its acceleration (here: the opposite of inertia)
    gives a negative mass: the record does not identify the body, and the fit says so."""
    t, q, force = _rigid_record()
    v = np.gradient(q, t)
    a = np.gradient(v, t)
    with pytest.raises(IdentificationError, match=r"fitted mass -.*a positive mass"):
        fit_rigid_body(t, q, force - 2.0 * MASS * a)


def test_read_record_csv_reads_the_named_columns(tmp_path: Path) -> None:
    t, q, force = _rigid_record(10.0)  # 25k rows
    path = tmp_path / "record.csv"
    extra = np.arange(t.size, dtype=float)
    table = np.column_stack([extra, force, q, t])
    np.savetxt(path, table, delimiter=",", header="index,F_N, x_m ,t_s", comments="", fmt="%.17g")
    tr, qr, fr = read_record_csv(path, time="t_s", position="x_m", force="F_N")
    assert tr.size == 25000
    assert np.array_equal(tr, t) and np.array_equal(qr, q) and np.array_equal(fr, force)


def _refusals(tmp_path: Path) -> list[tuple[Callable[[], object], str]]:
    x = np.linspace(0.0, 1e-4, 50)
    loop_x = np.concatenate([x, x[::-1]])
    loop_f = np.concatenate([40 * x / 1e-4, (40 * x / 1e-4)[::-1] - 10])
    rng = np.random.default_rng(1)
    t, q, force = _rigid_record(2.0)
    clipped = np.clip(force, None, 0.9 * force.max())
    one_way = np.linspace(0.0, 0.1, t.size)
    jittered = t.copy()
    jittered[100] += 0.3 * DT
    header = tmp_path / "bad.csv"
    header.write_text("time,position\n0,0\n")
    word = tmp_path / "word.csv"
    word.write_text("time,position,force\n0,0,1\n0.001,0,x\n")
    latin = tmp_path / "latin.csv"  # a header and a data row not in UTF-8
    latin.write_bytes(b"time,position,force\n0,0,1\n0.001,0,1\xb5\n")
    latin_header = tmp_path / "latin-header.csv"
    latin_header.write_bytes(b"time,position,force \xb5N\n0,0,1\n")
    return [
        (lambda: fit_maxwell_slip(np.zeros(50), np.zeros(50)), "no motion"),
        (lambda: fit_maxwell_slip(x[:6], x[:6]), "expected more than the 8 parameters"),
        (lambda: fit_maxwell_slip(x, 40 * x / 1e-4, method="least-squares"), "no reversal"),
        (lambda: fit_maxwell_slip(loop_x, rng.normal(0, 10, 100)), "expected a"),
        (lambda: fit_maxwell_slip(loop_x, loop_f, method="magic"), "expected one of"),
        (lambda: initial_stiffness(x[:3] * [1, 1, 1], [0.0, 30.0, 40.0]), "expected at least 3"),
        (lambda: presliding_displacement(x, 40 * x, branch="reversal"), "no reversal"),
        (lambda: fit_sinc(x, np.full(50, 3.0)), "does not change sign"),
        (lambda: estimate_frf(np.ones(20000), np.ones(20000), RATE), "has no power"),
        (lambda: estimate_frf(rng.normal(size=5000), rng.normal(size=5000), RATE), "one segment"),
        (
            lambda: fit_presliding_frf(Frf(np.array([1.0, 2.0]), np.ones(2, complex), np.ones(2))),
            "expected at least 3",
        ),
        (
            lambda: fit_presliding_frf(
                Frf(np.arange(1.0, 11.0), -np.ones(10, complex), np.ones(10))
            ),
            "does not look like",
        ),
        (lambda: fit_rigid_body(t[::-1], q, force), "strictly increasing"),
        (lambda: fit_rigid_body(jittered, q, force), "regular sampling"),
        (lambda: fit_rigid_body(t, np.zeros(t.size), force), "no motion"),
        (lambda: fit_rigid_body(t, one_way, force), "not separable"),
        (lambda: fit_rigid_body(t, q, clipped), "unclipped"),
        (lambda: fit_rigid_body(t[:100], q[:100], force[:100]), "at least 200"),
        (lambda: read_record_csv(header), "columns present: time, position"),
        (lambda: read_record_csv(word), "word.csv:3: column 'force': 'x' is not a number"),
        (lambda: read_record_csv(tmp_path / "none.csv"), "cannot be read"),
        (lambda: read_record_csv(latin), "latin.csv: UTF-8 text, got byte 0xb5"),
        (lambda: read_record_csv(latin_header), "latin-header.csv: UTF-8 text, got byte 0xb5"),
    ]


def test_every_refusal_names_the_data_and_what_was_expected(tmp_path: Path) -> None:
    for call, text in _refusals(tmp_path):
        with pytest.raises(IdentificationError, match=None) as caught:
            call()
        message = str(caught.value)
        assert text in message, message
        assert "\n" not in message


WIDTH, HEIGHT = 700, 450


def _varied(path: Path) -> float:
    pixels = image.imread(str(path))
    return float(pixels[..., :3].mean(axis=2).std())


def test_plots_write_pictures(tmp_path: Path, gms_loop: tuple[Array, ...]) -> None:
    x, f, _ = gms_loop
    fit = fit_maxwell_slip(x, f)
    loop = plot_hysteresis(x, f, [fit], tmp_path / "loop.png")
    b, a = _msd(2.0, 60.0, 2.0e5)
    rng = np.random.default_rng(2)
    force = rng.normal(size=25000)
    frf = estimate_frf(force, signal.lfilter(b, a, force), RATE)
    frf_path = plot_frf(
        frf, tmp_path / "frf.png", resonances=resonances(frf), model=fit_presliding_frf(frf)
    )
    t, q, rf = _rigid_record(2.0)
    rigid = plot_rigid_body(t, q, rf, fit_rigid_body(t, q, rf), tmp_path / "rigid.png")
    assert (loop, frf_path, rigid) == (
        tmp_path / "loop.png",
        tmp_path / "frf.png",
        tmp_path / "rigid.png",
    )
    assert image.imread(str(loop)).shape[:2] == (HEIGHT, WIDTH)
    for path in (loop, frf_path, rigid):
        assert _varied(path) > 0.05, path


# -- quantised records: the encoder's counts (the HapticMaster's 5.1 um) -----------------------

Q = 0.0102 / 2000  # m per count: 002's lead over its 2000-count encoder


def _counts(x: Array, phase: float) -> Array:
    """What an encoder of resolution Q reads (relative to rest) when rest sits at ``phase``
    of a count."""
    return np.floor(x / Q + phase) * Q


@pytest.fixture(scope="module")
def quantised_loop() -> tuple[Array, Array, Array]:
    """002 Table 6.1's GMS along a presliding loop of +-60 um (elements 3 and 4 never slip in
    it), read through the 5.1 um encoder: counts, force, the true displacement."""
    model = GMSFriction.from_saturation_forces(CURVE, K, W, 1.0e4)
    x, f = _loop(model, 6.0e-5, LOOP_SPEED, 5e-8)
    return _counts(x, 0.37), f, x


def test_quantised_maxwell_slip_reproduces_the_loop_and_lumps_what_one_count_hides(
    quantised_loop: tuple[Array, ...],
) -> None:
    x, f, _ = quantised_loop
    fit = fit_maxwell_slip(x, f, 4, "least-squares", quantisation=Q)
    assert fit.quantisation == Q
    assert fit.residual < 0.05 and fit.count_residual < 0.3
    # element 1 slips after 1.5 um, within a count: lumped, its stiffness bounded below
    assert fit.lumped >= 1 and fit.stiffness_bound <= K[0]
    assert fit.stiffnesses[0] >= fit.stiffness_bound
    # beyond one count the fitted virgin curve is the true one (the split into elements there
    # is not unique: element 2 and the never-slipping 3 and 4 shape it together)
    grid = np.linspace(Q, 6.0e-5, 200)
    true = np.minimum(np.outer(grid, K), _true_saturation()).sum(axis=1)
    fitted = np.minimum(np.outer(grid, fit.stiffnesses), fit.saturation_forces).sum(axis=1)
    assert np.max(np.abs(fitted - true)) < 0.03 * fit.force_range
    construction = fit_maxwell_slip(x, f, 4, "construction", quantisation=Q)
    assert construction.residual < 0.1


def test_quantised_lugre_loop_recovers_sigma0_and_the_loop_width(
    quantised_loop: tuple[Array, ...],
) -> None:
    sigma0 = 1.3e6  # N/m, 002 section 6.3
    model = LuGreFriction(CURVE, sigma0, 0.0)
    x, f = _loop(model, 3.0e-5, LOOP_SPEED, 5e-8)
    fit = fit_lugre_loop(_counts(x, 0.6), f, Q)
    assert fit.sigma0 == pytest.approx(sigma0, rel=0.15)
    assert fit.residual < 0.05
    assert initial_stiffness(_counts(x, 0.6), f, quantisation=Q) == fit.sigma0
    counts, force, truth = quantised_loop
    width = presliding_displacement(counts, force, branch="loop", quantisation=Q)
    assert abs(width - float(np.ptp(truth))) <= 2 * Q  # reversal to reversal, within a count each


def test_quantised_sinc_recovers_a0_and_xs() -> None:
    a0, xs = 33.0, 1.5e-4
    d = np.linspace(0.0, 1.6e-4, 4000)
    f = SincFit(a0, xs, 0.0).forces(d)
    fit = fit_sinc(_counts(d, 0.25), f, quantisation=Q)
    assert fit.amplitude == pytest.approx(a0, rel=0.02)
    assert fit.presliding_displacement == pytest.approx(xs, rel=0.05)
    assert fit.residual < 0.02


def test_quantised_fits_refuse_a_bad_resolution_and_a_loop_below_two_counts(
    quantised_loop: tuple[Array, ...],
) -> None:
    x, f, _ = quantised_loop
    with pytest.raises(IdentificationError, match="resolution > 0"):
        fit_maxwell_slip(x, f, quantisation=0.0)
    with pytest.raises(IdentificationError, match="crosses 1 count"):
        fit_maxwell_slip(np.minimum(x, Q), f, quantisation=Q)
