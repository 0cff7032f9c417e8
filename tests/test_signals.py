"""Reference signals against hand-derived values (times, periods, ends)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from smaexp import signals as S


def test_constant_shape_and_dtype():
    t = np.linspace(0, 1, 12).reshape(3, 4)
    y = S.Constant(value=2.5)(t)
    assert y.shape == (3, 4) and y.dtype == np.float64
    assert np.all(y == 2.5)
    assert S.Constant(value=3)(0.7) == 3.0  # scalars work too (0-d array)


def test_staircase_levels_and_switch_times():
    s = S.Staircase(levels=[0.0, 5.0, 2.0], times=[1.0, 3.0])
    t = np.array([-1.0, 0.0, 0.999, 1.0, 2.0, 2.999, 3.0, 100.0])
    np.testing.assert_array_equal(s(t), [0, 0, 0, 5, 5, 5, 2, 2])


def test_single_level_staircase_is_constant():
    assert np.all(S.Staircase(levels=[4.0], times=[])(np.arange(5.0)) == 4.0)


def test_step():
    s = S.Step(initial=1.0, final=-2.0, time=0.5)
    np.testing.assert_array_equal(s(np.array([0.0, 0.49, 0.5, 9.0])), [1, 1, -2, -2])


@pytest.mark.parametrize("levels,times,msg", [
    ([0, 1, 2], [1.0], "len(levels) - 1"),
    ([0, 1], [1.0, 2.0], "len(levels) - 1"),
    ([0, 1, 2], [2.0, 1.0], "strictly increasing"),
    ([0, 1, 2], [1.0, 1.0], "strictly increasing"),
    ([], [], "at least 1"),
    ([0, float("nan")], [1.0], "finite"),
    ([0, "a"], [1.0], "numbers"),
])
def test_staircase_validation(levels, times, msg):
    with pytest.raises(ValueError) as ei:
        S.Staircase(levels=levels, times=times)
    assert msg in str(ei.value)


def test_ramp_final_and_end():
    r = S.Ramp(initial=1.0, final=3.0, start=2.0, end=6.0)  # slope 0.5 /s
    t = np.array([0.0, 2.0, 3.0, 4.0, 6.0, 10.0])
    np.testing.assert_allclose(r(t), [1.0, 1.0, 1.5, 2.0, 3.0, 3.0])


def test_ramp_slope_and_final_gives_end():
    r = S.Ramp(initial=10.0, final=4.0, slope=-2.0, start=1.0)  # ends at t = 4
    np.testing.assert_allclose(r(np.array([0.0, 1.0, 2.5, 4.0, 5.0])), [10, 10, 7, 4, 4])


def test_ramp_slope_and_end():
    r = S.Ramp(initial=0.0, slope=3.0, start=0.0, end=2.0)
    np.testing.assert_allclose(r(np.array([1.0, 2.0, 3.0])), [3.0, 6.0, 6.0])


def test_ramp_unbounded():
    r = S.Ramp(initial=1.0, slope=0.5, start=1.0)
    np.testing.assert_allclose(r(np.array([0.0, 1.0, 101.0])), [1.0, 1.0, 51.0])


@pytest.mark.parametrize("kw", [
    dict(final=1.0), dict(end=1.0), dict(),
    dict(final=1.0, slope=1.0, end=1.0),
    dict(final=1.0, end=0.0, start=0.0),
    dict(final=-1.0, slope=1.0),
    dict(slope=1.0, end=-1.0),
])
def test_ramp_validation(kw):
    with pytest.raises(ValueError):
        S.Ramp(initial=0.0, **kw)


def test_sine_values_period_and_phase():
    s = S.Sine(offset=2.0, amplitude=3.0, frequency_hz=0.5)  # period 2 s
    np.testing.assert_allclose(s(np.array([0.0, 0.5, 1.0, 1.5, 2.0])), [2, 5, 2, -1, 2], atol=1e-12)
    c = S.Sine(amplitude=1.0, frequency_hz=1.0, phase_deg=90.0)  # a cosine
    t = np.linspace(0, 3, 301)
    np.testing.assert_allclose(c(t), np.cos(2 * np.pi * t), atol=1e-12)


def test_sine_start_delay_holds():
    s = S.Sine(offset=1.0, amplitude=1.0, frequency_hz=1.0, start=2.0)
    np.testing.assert_allclose(s(np.array([0.0, 1.9, 2.0, 2.25])), [1.0, 1.0, 1.0, 2.0], atol=1e-12)


def test_triangle_corners_and_linearity():
    tr = S.Triangle(offset=1.0, amplitude=2.0, frequency_hz=0.25)  # period 4 s
    np.testing.assert_allclose(tr(np.array([0.0, 0.5, 1.0, 2.0, 3.0, 3.5, 4.0, 5.0])),
                               [1, 2, 3, 1, -1, 0, 1, 3], atol=1e-12)
    # matches (2/pi) arcsin(sin(x)), the closed form of a sine-phased triangle
    t = np.linspace(0, 7, 701)
    np.testing.assert_allclose(tr(t), 1 + 2 * (2 / np.pi) * np.arcsin(np.sin(2 * np.pi * 0.25 * t)),
                               atol=1e-9)


def test_square_duty_and_levels():
    sq = S.Square(offset=2.0, amplitude=2.0, frequency_hz=1.0, duty=0.25)
    t = np.array([0.0, 0.2, 0.25, 0.9, 1.0, 1.1, 1.3])
    np.testing.assert_allclose(sq(t), [4, 4, 0, 0, 4, 4, 0])
    tt = np.arange(0, 10, 1e-3)
    assert np.mean(sq(tt) == 4.0) == pytest.approx(0.25, abs=2e-3)


@pytest.mark.parametrize("duty", [0.0, 1.0, -0.1, 2.0])
def test_square_duty_validation(duty):
    with pytest.raises(ValueError, match="duty"):
        S.Square(duty=duty)


def test_chirp_phase_and_frequency():
    f0, f1, d = 0.5, 2.5, 4.0
    ch = S.Chirp(amplitude=1.0, f0_hz=f0, f1_hz=f1, duration=d)
    # phase at tau is 2 pi (f0 tau + (f1 - f0) tau^2 / (2 d)); at tau = 2: 2 pi (1 + 1) -> sin = 0
    t = np.array([0.0, 2.0, 4.0])
    # at tau = 4: cycles = 2 + 4 = 6 -> sin = 0
    np.testing.assert_allclose(ch(t), [0.0, 0.0, 0.0], atol=1e-9)
    # cycles over [0, d] = f0 d + (f1 - f0) d / 2 = 6 -> 11 zero crossings inside (0, d)
    tt = np.linspace(1e-3, d - 1e-3, 400001)
    crossings = np.count_nonzero(np.diff(np.signbit(ch(tt))))
    assert crossings == 11
    # the first half cycle ends where f0 tau + (f1 - f0) tau^2 / (2 d) = 1/2
    a, b = (f1 - f0) / (2 * d), f0
    tau_half = (-b + math.sqrt(b * b + 4 * a * 0.5)) / (2 * a)
    assert ch(tau_half) == pytest.approx(0.0, abs=1e-12)
    assert ch(tau_half - 1e-3) > 0 > ch(tau_half + 1e-3)
    # after the sweep it continues at f1, phase continuous
    after = ch(np.array([d, d + 0.1, d + 1 / f1]))
    np.testing.assert_allclose(after, [0.0, math.sin(2 * math.pi * f1 * 0.1), 0.0], atol=1e-9)


def test_sine_product_is_eq27():
    u = S.SineProduct()
    t = np.linspace(0, 20, 2001)
    np.testing.assert_allclose(u(t), 45 + 25 * np.sin(0.5 * np.pi * t) * np.cos(0.8 * np.pi * t))
    # common period of sin(0.5 pi t) (4 s) and cos(0.8 pi t) (2.5 s) is 20 s
    np.testing.assert_allclose(u(t + 20.0), u(t), atol=1e-9)
    # at t = 1: 45 + 25 * 1 * cos(0.8 pi)
    assert u(1.0) == pytest.approx(45 + 25 * math.cos(0.8 * math.pi))


def test_table_interpolation_and_ends():
    tb = S.Table(time=[0.0, 1.0, 3.0], value=[0.0, 10.0, 0.0], start=1.0)
    np.testing.assert_allclose(tb(np.array([0.0, 1.0, 1.5, 2.0, 3.0, 4.0, 9.0])),
                               [0, 0, 5, 10, 5, 0, 0])


@pytest.mark.parametrize("time,value,msg", [
    ([0, 1, 1], [0, 1, 2], "strictly increasing"),
    ([0, 2, 1], [0, 1, 2], "strictly increasing"),
    ([0, 1], [0, 1, 2], "same length"),
    ([], [], "at least 1"),
])
def test_table_validation(time, value, msg):
    with pytest.raises(ValueError) as ei:
        S.Table(time=time, value=value)
    assert msg in str(ei.value)


def test_sum_and_add():
    s = S.Sum(components=[S.Constant(value=1.0), S.Step(initial=0.0, final=2.0, time=1.0)])
    np.testing.assert_allclose(s(np.array([0.0, 1.0])), [1.0, 3.0])
    s2 = S.Sine(amplitude=1.0, frequency_hz=1.0) + 3.0
    np.testing.assert_allclose(s2(np.array([0.25])), [4.0])
    assert np.all(S.Sum()(np.arange(3.0)) == 0.0)
    with pytest.raises(ValueError, match="components"):
        S.Sum(components=[1.0])


def test_kinds_registry_and_hyperparameters_unchanged():
    assert S.KINDS["sine_product"] is S.SineProduct
    levels = [0, 1]
    s = S.Staircase(levels=levels, times=[1])
    assert s.levels is levels
    assert "Staircase(" in repr(s)


@settings(max_examples=50, deadline=None)
@given(st.floats(-1e3, 1e3), st.floats(0.0, 1e3), st.floats(0.01, 50.0), st.floats(-360, 360))
def test_periodic_signals_stay_in_band_and_repeat(offset, amp, f, ph):
    t = np.linspace(0.0, 3.0 / f, 301)
    for cls in (S.Sine, S.Triangle):
        sig = cls(offset=offset, amplitude=amp, frequency_hz=f, phase_deg=ph)
        y = sig(t)
        assert np.all(y <= offset + amp + 1e-9 * (1 + abs(offset) + amp))
        assert np.all(y >= offset - amp - 1e-9 * (1 + abs(offset) + amp))
        np.testing.assert_allclose(sig(t + 1.0 / f), y, atol=1e-6 * (1 + amp + abs(offset)))


def _bits(x):
    return np.asarray(x, dtype=np.float64).view(np.int64)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=1, max_size=50))
def test_fraction_by_floor_is_np_mod_bit_for_bit(xs):
    """The periodic signals take ``cycles mod 1`` as ``cycles - floor(cycles)``: the same bits
    as ``np.mod(cycles, 1.0)`` for every double (negative ones, where numpy adds 1 to fmod's
    remainder, tiny ones, whose fraction rounds to 1.0, huge ones, +-0, +-inf, NaN)."""
    x = np.array(xs + [0.0, -0.0, -1e-300, -5e-324, 1 - 2**-53, -(1 - 2**-53), 2.0**52 + 0.5,
                       -(2.0**52) - 0.5, 2.0**53, np.inf, -np.inf, np.nan])
    with np.errstate(invalid="ignore"):
        old = np.mod(x, 1.0)
        new = x - np.floor(x)
    same = (_bits(old) == _bits(new)) | (np.isnan(old) & np.isnan(new))
    assert same.all(), x[~same]


@settings(max_examples=60, deadline=None)
@given(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3), st.floats(1e-4, 1e3), st.floats(-1e4, 1e4),
       st.floats(-100.0, 100.0), st.floats(0.01, 0.99))
def test_periodic_signals_are_their_np_mod_formula_bit_for_bit(offset, amp, f, ph, start, duty):
    """The periodic signals' in-place evaluation gives the bits of their defining formula
    ``offset + amplitude * w(np.mod(f max(t - start, 0) + phase / 360, 1))`` (the datasets of
    earlier versions were made by it)."""
    t = np.concatenate([np.arange(2000) * 1e-3, np.arange(200) * 7.3 - 50.0])
    s = np.mod(f * np.maximum(t - start, 0.0) + ph / 360.0, 1.0)
    waves = {S.Sine: np.sin(2.0 * np.pi * s),
             S.Triangle: np.where(s < 0.25, 4.0 * s, np.where(s < 0.75, 2.0 - 4.0 * s, 4.0 * s - 4.0)),
             S.Square: np.where(s < duty, 1.0, -1.0)}
    for cls, w in waves.items():
        kw = dict(offset=offset, amplitude=amp, frequency_hz=f, phase_deg=ph, start=start)
        if cls is S.Square:
            kw["duty"] = duty
        sig = cls(**kw)
        np.testing.assert_array_equal(_bits(sig(t)), _bits(offset + amp * w))
        assert _bits(sig(t[7])) == _bits(offset + amp * w[7])  # a scalar time: a 0-d array
        assert sig(t.reshape(10, -1)).shape == (10, 220)
