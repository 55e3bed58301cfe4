"""Naasz–Hall Lyapunov orbit guidance on classical elements.

Paper eqs. (2)–(18); SPEC §2.2. The guidance compares the chaser's elements
with desired elements (target elements plus formation offsets) and commands a
thrust acceleration u = −Gᵀ K η in the chaser's orbital frame O (RSW), where G
is the 5×3 Gauss variational matrix for (a, e, i, Ω, ω).

Range of validity
-----------------
G has 1/e and 1/sin i terms and ω, Ω are undefined for circular or
equatorial orbits; this form of the law is used only for
``e >= E_MIN`` and ``sin i >= SIN_I_MIN`` (both for the chaser and the desired
orbit). Outside that range :class:`GuidanceSingularityError` is raised.

Standard library only (the guidance FMU imports this module): vectors are tuples of floats.
"""
import math
from typing import NamedTuple, Optional, Sequence

from .elements import Elements, mean_from_true, rv2coe, true_from_mean, wrap_pi
from .errors import GuidanceSingularityError
from .vec import Mat3, Vec3, VecLike, cross, norm

#: [-] smallest eccentricity the element-based law accepts.
E_MIN = 1e-4
#: [-] smallest sin(i) the element-based law accepts.
SIN_I_MIN = 1e-3


class Gains(NamedTuple):
    """Diagonal of K for (a, e, i, Ω, ω) and the phase gain K_n.

    Units follow from u = −Gᵀ K η in m/s²: k_a in 1/s³ (η_a in m, G row a
    in s); k_e, k_i, k_raan, k_argp in m²/s³ (η in 1 or rad, G rows in s/m);
    k_n is dimensionless.
    """
    k_a: float
    k_e: float
    k_i: float
    k_raan: float
    k_argp: float
    k_n: float

    def diag(self) -> tuple[float, float, float, float, float]:
        """Diagonal of K, (k_a, k_e, k_i, k_raan, k_argp), units as in the class docstring."""
        return (self.k_a, self.k_e, self.k_i, self.k_raan, self.k_argp)


def check_validity(el: Elements, who: str) -> None:
    """Raise :class:`GuidanceSingularityError` when e or sin i is out of range."""
    if el.e < E_MIN:
        raise GuidanceSingularityError(
            f"{who} eccentricity {el.e:.3g} is below the guidance's range of validity "
            f"(e >= {E_MIN:g}; G has 1/e terms)")
    if abs(math.sin(el.i)) < SIN_I_MIN:
        raise GuidanceSingularityError(
            f"{who} inclination {math.degrees(el.i):.6g} deg gives sin i below the "
            f"guidance's range of validity (|sin i| >= {SIN_I_MIN:g}; G has 1/sin i terms)")


def _rsw_rows(r: VecLike, v: VecLike) -> Mat3:
    """Rows r̂, θ̂, ĥ of the O frame (plain floats; the master's NumPy version is frames.rsw_basis)."""
    rn = norm(r)
    rhat = (r[0] / rn, r[1] / rn, r[2] / rn)
    h = cross(r, v)
    hn = norm(h)
    hhat = (h[0] / hn, h[1] / hn, h[2] / hn)
    return rhat, cross(hhat, rhat), hhat


def _gauss_rows(el: Elements, mu: float) -> tuple[Vec3, Vec3, Vec3, Vec3, Vec3]:
    """Rows of G as tuples (plain floats); see :func:`gauss_matrix`."""
    a, e, i, _, w, nu = el
    p = a * (1.0 - e * e)
    h = math.sqrt(mu * p)
    r = p / (1.0 + e * math.cos(nu))
    th = w + nu
    sn, cn = math.sin(nu), math.cos(nu)
    st, ct = math.sin(th), math.cos(th)
    si, ci = math.sin(i), math.cos(i)
    return (
        (2.0 * a * a * e * sn / h, 2.0 * a * a * p / (h * r), 0.0),
        (p * sn / h, ((p + r) * cn + r * e) / h, 0.0),
        (0.0, 0.0, r * ct / h),
        (0.0, 0.0, r * st / (h * si)),
        (-p * cn / (h * e), (p + r) * sn / (h * e), -r * st * ci / (h * si)),
    )


def gauss_matrix(el: Elements, mu: float) -> tuple[Vec3, Vec3, Vec3, Vec3, Vec3]:
    """Gauss variational matrix G (5×3) for (a, e, i, Ω, ω), paper eq. (3).

    d[a, e, i, Ω, ω]/dt = G u with u = [u_r, u_θ, u_h] (m/s²) in the
    spacecraft's O frame.

    Parameters
    ----------
    el : Elements
        Osculating elements (SI, rad).
    mu : float
        [m^3/s^2]

    Returns
    -------
    tuple of 5 rows of 3 float
        Rows in units of m/(m/s²)/s = s (a row), s/m (e row), s/m (i, Ω, ω rows).
    """
    return _gauss_rows(el, mu)


def auto_gains(el_des: Elements, mu: float, t_thrust: float, k_n: float) -> Gains:
    """Automatic gains on the desired orbit, paper eqs. (14)–(18).

    Each K_j ≈ 1 / (t_t · max over ν of |row j of G|²), so that one firing of
    length t_t removes about the whole error in element j.

    Parameters
    ----------
    el_des : Elements
        Desired orbit (only a, e, i, ω are used).
    mu : float
        [m^3/s^2]
    t_thrust : float
        [s] thruster firing length t_t.
    k_n : float
        [-] phase (mean-motion) gain, passed through.
    """
    a, e, i, _, w, _ = el_des
    if not t_thrust > 0.0:
        raise GuidanceSingularityError(f"t_thrust must be > 0 s, got {t_thrust!r}")
    p = a * (1.0 - e * e)
    h = math.sqrt(mu * p)
    k_a = h * h / (4.0 * a ** 4 * (1.0 + e) ** 2) / t_thrust
    k_e = h * h / (4.0 * p * p) / t_thrust
    k_i = (h * (1.0 + e * math.cos(w + math.asin(e * math.sin(w))))
           / (p * (e * e * math.sin(w) ** 2 - 1.0))) ** 2 / t_thrust
    k_raan = (h * math.sin(i) * (e * math.sin(w + math.asin(e * math.cos(w))) - 1.0)
              / (p * (1.0 - e * e * math.cos(w) ** 2))) ** 2 / t_thrust
    k_argp = e * e * h * h * (1.0 - e * e / 4.0) / (4.0 * p * p) / t_thrust
    return Gains(k_a, k_e, k_i, k_raan, k_argp, k_n)


def desired_elements(el_target: Elements, offsets: Sequence[float],
                     mean_phase: bool = False) -> tuple[Elements, float]:
    """Desired chaser elements: target elements plus formation offsets.

    Parameters
    ----------
    el_target : Elements
    offsets : sequence of 6 float
        (offset_a [m], offset_e, offset_i, offset_raan, offset_argp,
        offset_theta [rad]); all zero for a rendezvous.
    mean_phase : bool
        False (SPEC §2.2): offset_theta is held on the true argument of
        latitude, θ* = θ_target + offset_theta. True: it is held on the *mean*
        argument of latitude u = M + ω, u* = u_target + offset_theta, so that
        constant offsets describe a force-free orbit when offset_a = 0 (both
        orbits then keep their mean-anomaly difference; the ROE slots of
        :mod:`orbatt_core.formation`).

    Returns
    -------
    tuple
        (Elements of the desired orbit, desired argument of latitude θ* [rad]).
    """
    da, de, di, dO, dw, dth = offsets
    argp = el_target.argp + dw
    if mean_phase:
        e_d = el_target.e + de
        m_d = mean_from_true(el_target.nu, el_target.e) + dth - dw   # u* − ω* = u_t + δu − ω*
        nu_d = true_from_mean(m_d, e_d)
        return Elements(el_target.a + da, e_d, el_target.i + di, el_target.raan + dO, argp, nu_d), argp + nu_d
    theta = el_target.theta + dth
    el = Elements(el_target.a + da, el_target.e + de, el_target.i + di,
                  el_target.raan + dO, argp, theta - argp)
    return el, theta


def phase_target_sma(a_des: float, dtheta: float, k_n: float) -> float:
    """Mean-motion control: the semi-major axis to steer to, paper eq. (13).

    ñ = n*(1 + K_n δθ) gives ã = a*(1 + K_n δθ)^(−2/3) (δM replaced by δθ).

    Parameters
    ----------
    a_des : float
        [m] desired semi-major axis a*.
    dtheta : float
        [rad] δθ = wrap(θ* − θ), desired minus chaser argument of latitude.
    k_n : float
        [-] phase gain.
    """
    x = 1.0 + k_n * dtheta
    if not x > 0.0:
        raise GuidanceSingularityError(
            f"phase gain k_n = {k_n:g} with δθ = {dtheta:.4g} rad gives 1 + k_n·δθ <= 0")
    return a_des * x ** (-2.0 / 3.0)


class GuidanceOutput(NamedTuple):
    """Result of one evaluation of the Naasz–Hall law.

    Attributes
    ----------
    accel_rsw : [m/s²] command in the chaser's O frame (radial, along, cross)
    accel_n : [m/s²] the same command in frame N
    errors : (err_a [m], err_e, err_i, err_raan, err_argp, err_theta [rad]),
        chaser minus desired, angles wrapped to (−π, π]
    eta : the five-element error η used by the law (a error against ã):
        (m, -, rad, rad, rad)
    """
    accel_rsw: Vec3
    accel_n: Vec3
    errors: tuple[float, float, float, float, float, float]
    eta: tuple[float, float, float, float, float]


def naasz_hall(chaser_r: VecLike, chaser_v: VecLike, target_r: VecLike, target_v: VecLike, mu: float,
               gains: Optional[Gains] = None, *, t_thrust: Optional[float] = None, k_n: float = 0.0,
               offsets: Sequence[float] = (0.0,) * 6, accel_max: float = 0.0,
               mean_phase: bool = False) -> GuidanceOutput:
    """Naasz–Hall guidance law with mean-motion control (paper eqs. 2–13).

    Parameters
    ----------
    chaser_r, chaser_v, target_r, target_v : sequence of 3 float
        [m], [m/s] inertial states.
    mu : float
        [m^3/s^2]
    gains : Gains, optional
        Manual gains; when None they are computed by :func:`auto_gains` from
        ``t_thrust`` and ``k_n`` on the desired orbit.
    t_thrust : float, optional
        [s] thruster firing length t_t of the automatic gains (needed when ``gains`` is None).
    k_n : float
        [-] phase gain of the automatic gains.
    offsets : sequence of 6 float
        Formation offsets, see :func:`desired_elements`.
    accel_max : float
        [m/s²] limit on |u|; 0 means unlimited. The direction is kept.
    mean_phase : bool
        How offset_theta is held, see :func:`desired_elements`.

    Returns
    -------
    GuidanceOutput
    """
    el_c = rv2coe(chaser_r, chaser_v, mu)
    el_t = rv2coe(target_r, target_v, mu)
    el_d, theta_d = desired_elements(el_t, offsets, mean_phase)
    check_validity(el_c, "chaser")
    check_validity(el_d, "desired")
    if gains is None:
        if t_thrust is None:
            raise GuidanceSingularityError("t_thrust must be > 0 s when no gains are given, got None")
        gains = auto_gains(el_d, mu, t_thrust, k_n)
    dtheta = wrap_pi(theta_d - el_c.theta)
    a_tilde = phase_target_sma(el_d.a, dtheta, gains.k_n)
    eta = (el_c.a - a_tilde, el_c.e - el_d.e, el_c.i - el_d.i,
           wrap_pi(el_c.raan - el_d.raan), wrap_pi(el_c.argp - el_d.argp))
    G = _gauss_rows(el_c, mu)
    k = (gains.k_a, gains.k_e, gains.k_i, gains.k_raan, gains.k_argp)
    w = [k[j] * eta[j] for j in range(5)]
    u0, u1, u2 = (-(G[0][c] * w[0] + G[1][c] * w[1] + G[2][c] * w[2] + G[3][c] * w[3] + G[4][c] * w[4])
                  for c in range(3))
    un = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    if accel_max > 0.0 and un > accel_max:
        u0, u1, u2 = u0 * (accel_max / un), u1 * (accel_max / un), u2 * (accel_max / un)
    O = _rsw_rows(chaser_r, chaser_v)
    u_n = (O[0][0] * u0 + O[1][0] * u1 + O[2][0] * u2,
           O[0][1] * u0 + O[1][1] * u1 + O[2][1] * u2,
           O[0][2] * u0 + O[1][2] * u1 + O[2][2] * u2)
    errors = (el_c.a - el_d.a, el_c.e - el_d.e, el_c.i - el_d.i,
              wrap_pi(el_c.raan - el_d.raan), wrap_pi(el_c.argp - el_d.argp), -dtheta)
    return GuidanceOutput((u0, u1, u2), u_n, errors, eta)


def lyapunov_value(eta: Sequence[float], gains: Gains) -> float:
    """V = ½ ηᵀ K η = ½ Σⱼ K_j η_j² of the guidance law (paper eq. 5), in m²/s³ (K of :class:`Gains`).

    Summed over j = a, e, i, Ω, ω in that order, each term η_j (K_j η_j).
    """
    k = gains.diag()
    return 0.5 * sum(float(eta[j]) * (k[j] * float(eta[j])) for j in range(5))
