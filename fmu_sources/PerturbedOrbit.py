"""FMU slave `PerturbedOrbit` (role `orbit`): thin adapter over orbatt_core.perturbed."""
from orbatt_core.kepler import semi_major_axis
from orbatt_core.perturbed import accel_drag, accel_srp, check_settings, density, make_perturbations, propagate
from orbatt_fmi import PortSlave


class PerturbedOrbit(PortSlave):
    def setup(self):
        self.check_parameters()
        ix, v = self.index, self.v
        self.p = make_perturbations(
            v[ix["mu"]], v[ix["j2"]], v[ix["r_eq"]], v[ix["rho_ref"]], v[ix["h_ref"]], v[ix["scale_height"]],
            v[ix["omega_atm"]], v[ix["mass"]], v[ix["cd"]], v[ix["drag_area"]], v[ix["p_srp"]], v[ix["cr"]],
            v[ix["srp_area"]], self.vec("sun_dir"), self.vec("sun_pole"), v[ix["sun_rate"]])
        self.rtol, self.atol = v[ix["rtol"]], v[ix["atol_m"]]
        check_settings(self.p, self.rtol, self.atol)
        self.r, self.vel = self.vec("r0"), self.vec("v0")
        semi_major_axis(self.r, self.vel, self.p.mu)   # refuses a non-elliptic start
        self._publish(0.0)

    def advance(self, t, h):
        self.r, self.vel = propagate(self.r, self.vel, self.vec("accel"), t, h, self.p, self.rtol, self.atol)
        self._publish(t + h)

    def _publish(self, t):
        p = self.p
        self.put("r", self.r)
        self.put("v", self.vel)
        self.put("accel_drag", accel_drag(self.r, self.vel, p))
        self.put("accel_srp", accel_srp(t, p))
        self.put("density", density(self.r, p.rho_ref, p.h_ref, p.scale_height, p.r_eq))
