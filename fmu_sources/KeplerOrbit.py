"""FMU slave `KeplerOrbit` (role `orbit`): thin adapter over orbatt_core.kepler."""
from orbatt_core.kepler import propagate_with_accel, semi_major_axis
from orbatt_fmi import PortSlave


class KeplerOrbit(PortSlave):
    def setup(self):
        self.check_parameters()
        self.mu = self.v[self.index["mu"]]
        self.r, self.vel = self.vec("r0"), self.vec("v0")
        semi_major_axis(self.r, self.vel, self.mu)   # refuses a non-elliptic start
        self.put("r", self.r)
        self.put("v", self.vel)

    def advance(self, t, h):
        self.r, self.vel = propagate_with_accel(self.r, self.vel, self.vec("accel"), h, self.mu)
        self.put("r", self.r)
        self.put("v", self.vel)
