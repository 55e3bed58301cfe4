"""Navigation errors: what the guidance and the controller see.

A navigation model outputs the truth plus a seeded error, updated at fixed update
times t_k = k·T (T = the update period, the sensor's or filter's output rate) and held
in between, so that the error sequence depends on the seed and on T only, never on how
the master steps. Each error channel (a 3-vector: position, velocity, attitude, rate)
is, per component j (Maybeck, *Stochastic Models, Estimation and Control*, vol. 1,
§4.12; Brown & Hwang, *Introduction to Random Signals and Applied Kalman Filtering*,
4th ed., §2.9 for the first-order Gauss–Markov process):

    e_k = b + m_k + w_k
    w_k ~ N(0, σ_w²) independent at each update (white noise of one sample)
    m_{k+1} = φ m_k + σ_m √(1 − φ²) n_k,  φ = exp(−T/τ),  n_k ~ N(0, 1)
    m_0 ~ N(0, σ_m²) (the process starts stationary)

so that E[e] = b, Var[e] = σ_w² + σ_m² and the autocorrelation of m is
σ_m² exp(−|Δt|/τ) for any T (the discretisation is exact). The random numbers come from
one stdlib :class:`random.Random` seeded with the model's seed, drawn in a fixed order
(for each update: each channel, each component, the white sample then the Markov one),
so a run is reproducible and one channel's realisation does not change with another
channel's σ. A model whose every σ and bias is zero adds nothing (its output is its
input, bit for bit) and draws no numbers.

Attitude errors are small rotations δθ [rad] of the estimated body frame B̂ from B
(expressed in B): σ_B̂/N = σ_B̂/B ⊕ σ_B/N with σ_B̂/B = tan(|δθ|/4) δθ/|δθ|.
"""
import math
import random
from dataclasses import dataclass
from typing import Mapping, Optional, Sequence, Union

from .errors import CoreError
from .mrp import principal_angle, relative_mrp, to_short
from .vec import Vec3, VecLike, norm

#: an update at t_k = k·T is taken from t ≥ t_k − UPDATE_SLACK·T (the master's time is a sum of steps)
UPDATE_SLACK = 1e-6


@dataclass(frozen=True)
class ErrorChannel:
    """The error model of one 3-vector (units of the vector: m, m/s, rad, rad/s).

    Attributes
    ----------
    white_sigma : σ_w, standard deviation of the white noise of one update (per component)
    markov_sigma : σ_m, steady-state standard deviation of the first-order Gauss–Markov term
    markov_tau : τ [s], its correlation time (> 0 when σ_m > 0)
    bias : b, a constant bias (per component)
    """
    white_sigma: float = 0.0
    markov_sigma: float = 0.0
    markov_tau: float = 1.0
    bias: Vec3 = (0.0, 0.0, 0.0)

    @property
    def zero(self) -> bool:
        """True when the channel adds no error at all."""
        return self.white_sigma == 0.0 and self.markov_sigma == 0.0 and not any(self.bias)

    @property
    def sigma(self) -> float:
        """√(σ_w² + σ_m²): the standard deviation of the error about its bias, per component."""
        return math.hypot(self.white_sigma, self.markov_sigma)


def check_channel(name: str, c: ErrorChannel) -> None:
    """Refuse a channel that has no meaning (one line naming ``name``)."""
    for what, x in (("white_sigma", c.white_sigma), ("markov_sigma", c.markov_sigma)):
        if not (math.isfinite(x) and x >= 0.0):
            raise CoreError(f"{name}_{what} = {x!r}: must be finite and >= 0")
    if c.markov_sigma > 0.0 and not (math.isfinite(c.markov_tau) and c.markov_tau > 0.0):
        raise CoreError(f"{name}_markov_tau = {c.markov_tau!r}: must be > 0 s when {name}_markov_sigma > 0")
    if not all(math.isfinite(b) for b in c.bias):
        raise CoreError(f"{name}_bias = {c.bias!r}: must be finite")


def update_index(t: float, period: float) -> int:
    """The index k of the last update at or before t [s] (update times k·period)."""
    return math.floor(t / period + UPDATE_SLACK)


_TWOPI = 2.0 * math.pi


def _pairs(rng: random.Random, n: int) -> list[float]:
    """random.gauss's Box–Muller pairs written out (see :func:`gauss_pairs`)."""
    u, cos, sin, log, sqrt, twopi = rng.random, math.cos, math.sin, math.log, math.sqrt, _TWOPI
    out: list[float] = []
    append = out.append
    for _ in range(n):
        x2pi = u() * twopi
        g2rad = sqrt(-2.0 * log(1.0 - u()))
        append(0.0 + cos(x2pi) * g2rad * 1.0)
        append(0.0 + sin(x2pi) * g2rad * 1.0)
    return out


def _pairs_match_random() -> bool:
    """True when :func:`_pairs` draws what this Python's random.gauss draws (checked once, on import)."""
    a, b = random.Random(20261223), random.Random(20261223)
    return _pairs(a, 4) == [b.gauss(0.0, 1.0) for _ in range(8)] and a.getstate() == b.getstate()


_PAIRS_MATCH = _pairs_match_random()


def gauss_pairs(rng: random.Random, n: int) -> list[float]:
    """2n standard normal draws: the values of 2n calls of ``rng.gauss(0.0, 1.0)``, leaving ``rng``
    in the same state.

    random.gauss draws its normals in Box–Muller pairs (the second kept for the next call);
    written out here, because a call of it costs more than the draw (the navigation errors draw
    millions). Where this Python's random.gauss differs from the pairs written out (checked on
    import), or a pair was left half used, the draws are its calls.
    """
    if not _PAIRS_MATCH or getattr(rng, "gauss_next", None) is not None:
        return [rng.gauss(0.0, 1.0) for _ in range(2 * n)]
    return _pairs(rng, n)


class ErrorSequence:
    """The errors of several channels at the update times k·T, from one seed.

    ``errors(t)`` gives the errors of every channel (a tuple of 3-vectors) held since the
    last update at or before t; updates are drawn in order as time goes on (t may be
    asked again or later, never earlier than the last update asked). ``state()`` and
    ``restore()`` save and restore everything the sequence depends on (for an FMU's
    get/set state)."""

    def __init__(self, channels: Sequence[ErrorChannel], period: float, seed: float) -> None:
        if not (math.isfinite(period) and period > 0.0):
            raise CoreError(f"update_period = {period!r}: must be > 0 s")
        self.channels = tuple(channels)
        self.period = float(period)
        self.zero = all(c.zero for c in self.channels)
        self._phi = tuple(math.exp(-self.period / c.markov_tau) if c.markov_sigma > 0.0 else 0.0
                          for c in self.channels)
        # the drive's scale σ_m √(1 − φ²) of each channel, once (not per draw)
        self._q = tuple(c.markov_sigma * math.sqrt(1.0 - phi * phi) for c, phi in zip(self.channels, self._phi))
        if not (math.isfinite(seed) and seed == int(seed) and 0 <= seed <= 2.0 ** 53):
            raise CoreError(f"seed = {seed!r}: must be an integer in [0, 2^53]")
        self._rng = random.Random(int(seed))
        self.k = -1                                       # the last update drawn (none yet)
        self._m: list[list[float]] = [[0.0, 0.0, 0.0] for _ in self.channels]
        self._e: tuple[Vec3, ...] = tuple(c.bias for c in self.channels)

    def _update(self) -> None:
        first = self.k < 0
        z = gauss_pairs(self._rng, 3 * len(self.channels))     # (w, n) of each component in turn
        out = []
        i = 0
        # per component: m ← σ_m n (first update) or φ m + q n, then e = bias + m + σ_w w
        for c, phi, q, m in zip(self.channels, self._phi, self._q, self._m):
            (b0, b1, b2), white = c.bias, c.white_sigma
            w0, n0, w1, n1, w2, n2 = z[i:i + 6]
            i += 6
            if first:
                markov = c.markov_sigma
                m0, m1, m2 = markov * n0, markov * n1, markov * n2
            else:
                m0, m1, m2 = phi * m[0] + q * n0, phi * m[1] + q * n1, phi * m[2] + q * n2
            m[0], m[1], m[2] = m0, m1, m2
            out.append((b0 + m0 + white * w0, b1 + m1 + white * w1, b2 + m2 + white * w2))
        self._e = tuple(out)
        self.k += 1

    def errors(self, t: float) -> tuple[Vec3, ...]:
        """The errors held at time t [s] (the bias alone before t = 0)."""
        if self.zero:
            return self._e
        k = update_index(t, self.period)
        while self.k < k:
            self._update()
        return self._e

    def state(self) -> tuple:
        """Everything the sequence's future depends on."""
        return (self._rng.getstate(), self.k, [list(m) for m in self._m], self._e)

    def restore(self, state: tuple) -> None:
        """Go back to a :meth:`state`."""
        rng, self.k, m, self._e = state
        self._rng.setstate(rng)
        self._m = [list(x) for x in m]


def add_error(x: VecLike, e: VecLike) -> Vec3:
    """x + e per component, with x unchanged (bit for bit, the sign of a zero kept) where e is 0."""
    return (x[0] + e[0] if e[0] else x[0], x[1] + e[1] if e[1] else x[1], x[2] + e[2] if e[2] else x[2])


def rotation_mrp(dtheta: VecLike) -> Vec3:
    """σ of the rotation by the rotation vector δθ [rad]: tan(|δθ|/4) δθ/|δθ| (0 for 0)."""
    a = norm(dtheta)
    if a == 0.0:
        return (0.0, 0.0, 0.0)
    f = math.tan(a / 4.0) / a
    return (dtheta[0] * f, dtheta[1] * f, dtheta[2] * f)


def rotation_vector(s: VecLike) -> Vec3:
    """The rotation vector δθ [rad] of σ (short set): 4 atan|σ| σ/|σ| (inverse of :func:`rotation_mrp`)."""
    s = to_short(s)
    n = norm(s)
    if n == 0.0:
        return (0.0, 0.0, 0.0)
    f = principal_angle(s) / n
    return (s[0] * f, s[1] * f, s[2] * f)


def perturb_attitude(sigma: VecLike, dtheta: VecLike) -> Vec3:
    """σ_B̂/N: the attitude σ = σ_B/N turned by the small rotation δθ [rad] expressed in B
    (σ_B̂/B ⊕ σ_B/N, short set); σ itself, bit for bit, when δθ is zero."""
    if not (dtheta[0] or dtheta[1] or dtheta[2]):
        return (sigma[0], sigma[1], sigma[2])
    return relative_mrp(rotation_mrp(dtheta), (-sigma[0], -sigma[1], -sigma[2]))


def attitude_error(sigma_est: VecLike, sigma: VecLike) -> Vec3:
    """δθ [rad] of the estimate from the truth, in B: the rotation vector of σ_B̂/B."""
    return rotation_vector(relative_mrp(sigma_est, sigma))


class OrbitNavigationLogic:
    """What the guidance sees of both orbits: the truth plus seeded errors.

    ``relative`` true: the errors are those of the chaser's position and velocity relative
    to the target (the target's state passes unchanged, the chaser's carries the error);
    false: each spacecraft's absolute state carries its own independent error of the same
    model (the relative error is then √2 times as large). Errors in N."""

    def __init__(self, position: ErrorChannel, velocity: ErrorChannel, period: float, seed: float,
                 relative: bool = True) -> None:
        check_channel("position", position)
        check_channel("velocity", velocity)
        self.relative = bool(relative)
        ch = (position, velocity) if self.relative else (position, velocity, position, velocity)
        self.seq = ErrorSequence(ch, period, seed)

    def estimate(self, t: float, chaser: tuple[VecLike, VecLike], target: tuple[VecLike, VecLike]
                 ) -> tuple[tuple[Vec3, Vec3], tuple[Vec3, Vec3]]:
        """((chaser r, v), (target r, v)) as navigation gives them at t [s] (m, m/s, N)."""
        e = self.seq.errors(t)
        rc, vc = add_error(chaser[0], e[0]), add_error(chaser[1], e[1])
        if self.relative:
            rt, vt = (target[0][0], target[0][1], target[0][2]), (target[1][0], target[1][1], target[1][2])
        else:
            rt, vt = add_error(target[0], e[2]), add_error(target[1], e[3])
        return (rc, vc), (rt, vt)


class AttitudeNavigationLogic:
    """What the controller sees of the attitude: σ turned by a seeded small rotation (star
    tracker), ω plus a seeded error (gyro)."""

    def __init__(self, attitude: ErrorChannel, rate: ErrorChannel, period: float, seed: float) -> None:
        check_channel("attitude", attitude)
        check_channel("rate", rate)
        self.seq = ErrorSequence((attitude, rate), period, seed)

    def estimate(self, t: float, sigma: VecLike, omega: VecLike) -> tuple[Vec3, Vec3]:
        """(σ_B̂/N, ω̂ [rad/s] in B) as navigation gives them at t [s]."""
        e = self.seq.errors(t)
        return perturb_attitude(sigma, e[0]), add_error(omega, e[1])


def channel(white_sigma: float, markov_sigma: float = 0.0, markov_tau: float = 1.0,
            bias: Optional[VecLike] = None) -> ErrorChannel:
    """An :class:`ErrorChannel` from floats (the FMUs' parameters)."""
    b = (0.0, 0.0, 0.0) if bias is None else (float(bias[0]), float(bias[1]), float(bias[2]))
    return ErrorChannel(float(white_sigma), float(markov_sigma), float(markov_tau), b)


def channel_from(values: Mapping[str, Union[float, bool]], name: str) -> ErrorChannel:
    """The error channel ``name`` from a navigation model's parameters by FMU name
    (``{name}_white_sigma``, ``{name}_markov_sigma``, ``{name}_markov_tau``, ``{name}_bias[1..3]``)."""
    return channel(float(values[f"{name}_white_sigma"]), float(values[f"{name}_markov_sigma"]),
                   float(values[f"{name}_markov_tau"]), [float(values[f"{name}_bias[{k}]"]) for k in (1, 2, 3)])


def orbit_navigation(values: Mapping[str, Union[float, bool]]) -> OrbitNavigationLogic:
    """The OrbitNavigation model from its parameters by FMU name."""
    return OrbitNavigationLogic(channel_from(values, "position"), channel_from(values, "velocity"),
                                float(values["update_period"]), float(values["seed"]), bool(values["relative"]))


def attitude_navigation(values: Mapping[str, Union[float, bool]]) -> AttitudeNavigationLogic:
    """The AttitudeNavigation model from its parameters by FMU name."""
    return AttitudeNavigationLogic(channel_from(values, "attitude"), channel_from(values, "rate"),
                                   float(values["update_period"]), float(values["seed"]))
