"""FMU slave `CowellJ2Orbit` (role `orbit`): thin adapter over orbatt_core.cowell."""
from orbatt_core.cowell import check_settings, propagate
from orbatt_core.kepler import semi_major_axis
from orbatt_fmi import PortSlave


class CowellJ2Orbit(PortSlave):
    def setup(self):
        self.check_parameters()
        ix, v = self.index, self.v
        self.mu, self.j2, self.r_eq = v[ix["mu"]], v[ix["j2"]], v[ix["r_eq"]]
        self.rtol, self.atol = v[ix["rtol"]], v[ix["atol_m"]]
        check_settings(self.mu, self.j2, self.r_eq, self.rtol, self.atol)
        self.r, self.vel = self.vec("r0"), self.vec("v0")
        semi_major_axis(self.r, self.vel, self.mu)   # refuses a non-elliptic start
        self.put("r", self.r)
        self.put("v", self.vel)

    def advance(self, t, h):
        self.r, self.vel = propagate(self.r, self.vel, self.vec("accel"), h, self.mu, self.j2,
                                     self.r_eq, self.rtol, self.atol)
        self.put("r", self.r)
        self.put("v", self.vel)
