"""FMU slave `NaaszHallGuidance` (role `guidance`): thin adapter over orbatt_core.guidance."""
from orbatt_core.formation import OFFSET_NAMES
from orbatt_core.guidance import Gains, naasz_hall
from orbatt_fmi import PortSlave

_ERRORS = ("err_a", "err_e", "err_i", "err_raan", "err_argp", "err_theta")


class NaaszHallGuidance(PortSlave):
    FEEDTHROUGH = True

    def setup(self):
        self.check_parameters()
        ix, v = self.index, self.v
        self.mu = v[ix["mu"]]
        self.t_thrust = v[ix["t_thrust"]]
        self.k_n = v[ix["k_n"]]
        self.accel_max = v[ix["accel_max"]]
        self.offsets = tuple(v[ix[n]] for n in OFFSET_NAMES)
        self.mean_phase = bool(v[ix["offset_mean_phase"]])
        self.gains = None if v[ix["auto_gains"]] else Gains(
            v[ix["k_a"]], v[ix["k_e"]], v[ix["k_i"]], v[ix["k_raan"]], v[ix["k_argp"]], self.k_n)

    def compute(self):
        out = naasz_hall(self.vec("chaser_r"), self.vec("chaser_v"), self.vec("target_r"),
                         self.vec("target_v"), self.mu, self.gains, t_thrust=self.t_thrust,
                         k_n=self.k_n, offsets=self.offsets, accel_max=self.accel_max,
                         mean_phase=self.mean_phase)
        self.put("accel_cmd", out.accel_n)
        self.put("accel_rsw", out.accel_rsw)
        u0, u1, u2 = out.accel_rsw
        self.put("accel_norm", (u0 * u0 + u1 * u1 + u2 * u2) ** 0.5)    # [m/s2] |u|
        for name, value in zip(_ERRORS, out.errors):
            self.put(name, value)
