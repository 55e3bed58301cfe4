"""Navigation errors (orbatt_core.navigation) against their defining statistics.

Truth: the parameters themselves. Over a long run (100,000 updates) the sample mean of
each component is the bias, the sample standard deviation is √(σ_w² + σ_m²), the white
term is uncorrelated from one update to the next, and the Gauss–Markov term's
autocorrelation at lag Δt is exp(−Δt/τ) (Brown & Hwang §2.9); each within a few
standard errors of the estimate. Also: the same seed gives the same numbers whatever
the times asked (step-size independence), zero errors give the input bit for bit, and
the attitude perturbation is a rotation of the asked angle.
"""
import math

import numpy as np
import pytest

from orbatt_core import CoreError
from orbatt_core import navigation as N
from orbatt_core.mrp import principal_angle, relative_mrp

pytestmark = pytest.mark.core

K = 100_000


def _series(ch, period=1.0, seed=7, n=K):
    seq = N.ErrorSequence((ch,), period, seed)
    return np.array([seq.errors(k * period)[0] for k in range(n)])


def _autocorr(x, lag):
    x = x - x.mean()
    return float(np.dot(x[:-lag], x[lag:]) / np.dot(x, x))


def test_white_noise_statistics():
    x = _series(N.channel(0.5, bias=(1.0, -2.0, 0.0)))
    se_mean = 0.5 / math.sqrt(K)
    assert np.all(np.abs(x.mean(axis=0) - (1.0, -2.0, 0.0)) < 5 * se_mean)
    assert np.all(np.abs(x.std(axis=0) / 0.5 - 1.0) < 5 / math.sqrt(2 * K))
    for j in range(3):
        assert abs(_autocorr(x[:, j], 1)) < 5 / math.sqrt(K)
    # components independent of each other
    assert abs(np.corrcoef(x[:, 0], x[:, 1])[0, 1]) < 5 / math.sqrt(K)


@pytest.mark.parametrize("period", [1.0, 0.25])
def test_gauss_markov_statistics(period):
    tau, sm = 20.0, 0.3
    x = _series(N.channel(0.0, sm, tau), period=period)
    n_eff = K * period / (2 * tau)           # independent samples of a correlated series
    assert np.all(np.abs(x.mean(axis=0)) < 5 * sm / math.sqrt(n_eff))
    assert np.all(np.abs(x.std(axis=0) / sm - 1.0) < 5 / math.sqrt(n_eff))
    for lag_s in (tau / 2, tau, 2 * tau):
        lag = round(lag_s / period)
        r = np.mean([_autocorr(x[:, j], lag) for j in range(3)])
        assert abs(r - math.exp(-lag * period / tau)) < 5 / math.sqrt(3 * n_eff), (lag_s, r)


def test_white_plus_markov_standard_deviation():
    ch = N.channel(0.4, 0.3, 5.0, (0.1, 0.2, 0.3))
    x = _series(ch)
    assert ch.sigma == pytest.approx(0.5)
    n_eff = K / 10
    assert np.all(np.abs(x.std(axis=0) / 0.5 - 1.0) < 5 / math.sqrt(n_eff))
    assert np.all(np.abs(x.mean(axis=0) - (0.1, 0.2, 0.3)) < 5 * 0.5 / math.sqrt(n_eff))
    # the white part alone decorrelates in one update: lag-1 correlation below φ
    r1 = _autocorr(x[:, 0], 1)
    assert abs(r1 - 0.09 / 0.25 * math.exp(-1 / 5.0)) < 0.02


def test_same_seed_same_numbers_whatever_the_steps():
    ch = N.channel(1.0, 2.0, 30.0, (0.5, 0.0, 0.0))
    a, b = N.ErrorSequence((ch, ch), 1.0, 42), N.ErrorSequence((ch, ch), 1.0, 42)
    times_a = [0.5 * k for k in range(4001)]            # a 0.5-s master step
    times_b = [10.0 * k for k in range(201)]            # a 10-s master step
    got_a = {t: a.errors(t) for t in times_a}
    got_b = {t: b.errors(t) for t in times_b}
    for t in times_b:
        assert got_a[t] == got_b[t]
    # held between updates, a new value at each update
    assert got_a[0.0] == got_a[0.5] != got_a[1.0]
    # a time that is a sum of steps a little below the update time takes the update
    s = N.ErrorSequence((ch,), 1.0, 42)
    t = sum([0.1] * 30)                                   # 2.9999999999999996
    assert s.errors(t) == N.ErrorSequence((ch,), 1.0, 42).errors(3.0)
    # another seed: other numbers
    assert N.ErrorSequence((ch,), 1.0, 43).errors(5.0) != N.ErrorSequence((ch,), 1.0, 42).errors(5.0)


def test_state_and_restore_repeat_the_future():
    seq = N.ErrorSequence((N.channel(1.0, 1.0, 3.0),), 1.0, 3)
    seq.errors(10.0)
    saved = seq.state()
    later = [seq.errors(t) for t in range(11, 30)]
    seq.restore(saved)
    assert [seq.errors(t) for t in range(11, 30)] == later


def test_zero_errors_pass_the_truth_bit_for_bit():
    zero = N.channel(0.0)
    nav = N.OrbitNavigationLogic(zero, zero, 1.0, 1, relative=False)
    rc, vc, rt, vt = (-0.0, 1.1, 7e6), (0.1, -0.0, 3.3), (1.0, 2.0, 3.0), (0.0, -0.0, 1e-300)
    (erc, evc), (ert, evt) = nav.estimate(5.0, (rc, vc), (rt, vt))
    for got, want in ((erc, rc), (evc, vc), (ert, rt), (evt, vt)):
        assert [math.copysign(1, g) for g in got] == [math.copysign(1, w) for w in want] and got == want
    att = N.AttitudeNavigationLogic(zero, zero, 0.5, 1)
    s, w = (-0.0, 0.2, -0.1), (1e-3, -0.0, 0.0)
    es, ew = att.estimate(3.0, s, w)
    assert es == s and ew == w and math.copysign(1, es[0]) == -1 and math.copysign(1, ew[1]) == -1


def test_relative_navigation_leaves_the_target_unchanged():
    nav = N.OrbitNavigationLogic(N.channel(0.1), N.channel(1e-3), 1.0, 9, relative=True)
    c, t = ((7e6, 0.0, 0.0), (0.0, 7.5e3, 0.0)), ((7e6, 2e3, 0.0), (0.0, 7.5e3, 1.0))
    (rc, vc), (rt, vt) = nav.estimate(0.0, c, t)
    assert (rt, vt) == t and rc != c[0] and vc != c[1]
    absolute = N.OrbitNavigationLogic(N.channel(0.1), N.channel(1e-3), 1.0, 9, relative=False)
    (_, _), (rt2, _) = absolute.estimate(0.0, c, t)
    assert rt2 != t[0]


def test_attitude_error_is_a_rotation_of_the_asked_angle():
    sigma = (0.1, -0.3, 0.2)
    dtheta = (2e-4, -1e-4, 5e-5)
    est = N.perturb_attitude(sigma, dtheta)
    assert principal_angle(relative_mrp(est, sigma)) == pytest.approx(math.sqrt(sum(x * x for x in dtheta)),
                                                                      rel=1e-9)
    assert N.attitude_error(est, sigma) == pytest.approx(dtheta, rel=1e-7)
    # large angles: exact inverse
    big = (0.5, 1.0, -0.7)
    assert N.rotation_vector(N.rotation_mrp(big)) == pytest.approx(big, rel=1e-12)
    # each against its formula (σ = tan(|δθ|/4) δθ/|δθ|, Schaub & Junkins' MRP of a principal rotation),
    # not only each other: a shared mistake (tan(θ/2), a flipped axis) would pass the round trip
    n = math.sqrt(sum(x * x for x in big))
    assert N.rotation_mrp(big) == pytest.approx(tuple(math.tan(n / 4) * x / n for x in big), rel=1e-12)
    # the relative rotation of est from sigma is the MRP of δθ: its direction too, not only its size
    a = math.sqrt(sum(x * x for x in dtheta))
    assert relative_mrp(est, sigma) == pytest.approx(tuple(math.tan(a / 4) * x / a for x in dtheta), rel=1e-6)


def test_attitude_noise_statistics_through_the_mrp():
    sig_rad = 10.0 / 206264.806          # a 10-arcsec star tracker
    att = N.AttitudeNavigationLogic(N.channel(sig_rad), N.channel(0.0), 0.5, 11)
    sigma = (0.2, 0.1, -0.4)
    d = np.array([N.attitude_error(att.estimate(0.5 * k, sigma, (0.0, 0.0, 0.0))[0], sigma) for k in range(50_000)])
    assert np.all(np.abs(d.std(axis=0) / sig_rad - 1.0) < 5 / math.sqrt(2 * 50_000))
    assert np.all(np.abs(d.mean(axis=0)) < 5 * sig_rad / math.sqrt(50_000))


@pytest.mark.parametrize("bad, word", [
    (N.channel(-1.0), "position_white_sigma"),
    (N.channel(0.0, 1.0, 0.0), "position_markov_tau"),
    (N.channel(float("nan")), "position_white_sigma"),
])
def test_bad_channels_are_refused(bad, word):
    with pytest.raises(CoreError, match=word):
        N.OrbitNavigationLogic(bad, N.channel(0.0), 1.0, 0)


def test_bad_period_is_refused():
    with pytest.raises(CoreError, match="update_period"):
        N.ErrorSequence((N.channel(1.0),), 0.0, 0)


def test_gauss_pairs_draw_what_random_gauss_draws():
    """The navigation's Box–Muller pairs written out (N.gauss_pairs) are random.gauss's draws, value for
    value, and leave the generator where 2n calls of it leave it; with a pair half used (a call of
    rng.gauss before) they are its calls. And the written-out pairs are what this Python uses
    (_PAIRS_MATCH), else the speed-up would be gone without a sign."""
    import random
    assert N._PAIRS_MATCH
    for seed in (0, 1, 2, 12345, 2 ** 53):
        a, b = random.Random(seed), random.Random(seed)
        got = N.gauss_pairs(a, 500)
        want = [b.gauss(0.0, 1.0) for _ in range(1000)]
        assert got == want and a.getstate() == b.getstate()
        a.gauss(0.0, 1.0)                          # half a pair left in the generator
        b.gauss(0.0, 1.0)
        assert N.gauss_pairs(a, 3) == [b.gauss(0.0, 1.0) for _ in range(6)] and a.getstate() == b.getstate()
    # standard normal (checked against the distribution, not only against random.gauss)
    z = N.gauss_pairs(random.Random(7), 50000)
    mean = sum(z) / len(z)
    var = sum((x - mean) ** 2 for x in z) / (len(z) - 1)
    assert abs(mean) < 4 / math.sqrt(len(z)) and abs(var - 1.0) < 0.02


def test_the_sequence_is_its_definition_drawn_with_random_gauss_to_the_bit():
    """ErrorSequence's written-out update against the definition, drawn one random.gauss at a time:
    per update, channel and component w, n ~ N(0, 1); m = σ_m n at the first update, φ m + q n
    after (φ = exp(−T/τ), q = σ_m √(1 − φ²)); e = bias + m + σ_w w."""
    import random
    chans = (N.ErrorChannel(0.1, 0.05, 300.0, (1e-3, -2e-3, 0.5)), N.ErrorChannel(2.0, 0.0, 1.0, (0.0, 0.0, 0.0)),
             N.ErrorChannel(0.0, 1.5, 7.0, (0.2, 0.0, -0.1)))
    period = 0.5
    seq = N.ErrorSequence(chans, period, 4242)
    rng = random.Random(4242)
    m = [[0.0] * 3 for _ in chans]
    for k in range(300):
        want = []
        for c, mc in zip(chans, m):
            phi = math.exp(-period / c.markov_tau) if c.markov_sigma > 0.0 else 0.0
            q = c.markov_sigma * math.sqrt(1.0 - phi * phi)
            e = []
            for j in range(3):
                w, n = rng.gauss(0.0, 1.0), rng.gauss(0.0, 1.0)
                mc[j] = c.markov_sigma * n if k == 0 else phi * mc[j] + q * n
                e.append(c.bias[j] + mc[j] + c.white_sigma * w)
            want.append(tuple(e))
        assert seq.errors(k * period) == tuple(want)
