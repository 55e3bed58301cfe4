"""The FMI adapter orbatt_fmi.PortSlave with a small test slave: error handling contract.

pythonfmu 0.7 releases a slave's Python objects twice when one of its methods
raises (handle_py_exception, then the destructor), corrupting the process; so no
exception may leave the slave, and a feedthrough slave must never publish NaN.
"""
import math

import pytest

from slave_helpers import assert_init_fails, log_lines, make_slave, slave_get, slave_set
from orbatt_core.errors import NonFiniteError
from orbatt_core.interfaces import scalar, vector
from orbatt_fmi import PortSlave

pytestmark = pytest.mark.slaves


class Probe(PortSlave):
    """y = f(x), direct feedthrough; parameter mode selects a failure."""
    PORTS = (scalar("mode", "parameter", "", "0 ok, 1 bad setup, 2 internal error in setup", 0.0)
             + scalar("x", "input", "m", "input", 1.0)
             + scalar("y", "output", "m", "2 x", 2.0)
             + scalar("z", "output", "m", "x squared", 1.0))
    MODEL_DESCRIPTION = "test probe"
    FEEDTHROUGH = True

    def setup(self):
        mode = self.v[self.index["mode"]]
        if mode == 1:
            raise NonFiniteError("bad parameter")
        if mode == 2:
            raise ZeroDivisionError("division by zero")

    def compute(self):
        x = self.v[self.index["x"]]
        if x < 0:
            raise NonFiniteError("negative x")
        self.put("y", 2 * x)
        self.put("z", x * x if x < 100 else math.nan)   # z written after y, then found NaN


def test_feedthrough_keeps_last_valid_outputs_when_the_check_fails():
    s = make_slave(Probe, "p")
    slave_set(s, x=3.0)
    assert (slave_get(s, "y"), slave_get(s, "z")) == (6.0, 9.0)
    slave_set(s, x=200.0)                    # compute writes y = 400, z = NaN, then the check fails
    assert (slave_get(s, "y"), slave_get(s, "z")) == (6.0, 9.0)
    assert any("Probe 'p': output z is not finite" in m for m in log_lines(s))
    assert s.do_step(0.0, 1.0) is False
    slave_set(s, x=-1.0)                     # core error before any output is written
    assert slave_get(s, "y") == 6.0
    assert s.do_step(0.0, 1.0) is False
    assert "negative x" in log_lines(s)[-1]
    slave_set(s, x=4.0)
    assert s.do_step(0.0, 1.0) is True and slave_get(s, "z") == 16.0


@pytest.mark.parametrize("mode, text", [(1, "Probe 'q': bad parameter"),
                                        (2, "Probe 'q': internal error ZeroDivisionError: division by zero")])
def test_failed_initialisation_is_logged_not_raised(mode, text):
    s = Probe(instance_name="q")
    slave_set(s, mode=float(mode))
    assert_init_fails(s, text)
    slave_set(s, x=5.0)                      # new inputs do not revive an uninitialised slave
    assert s.do_step(2.0, 1.0) is False
    assert slave_get(s, "y") == 2.0          # start value, not computed


class Block(PortSlave):
    """Two 3-vector inputs and their sum as output, to test runs of value references."""
    PORTS = (vector("a", "input", "m", "a", (1.0, 2.0, 3.0))
             + vector("b", "input", "m", "b", (10.0, 20.0, 30.0))
             + vector("c", "output", "m", "a + b", (11.0, 22.0, 33.0)))
    MODEL_DESCRIPTION = "test block"
    FEEDTHROUGH = True

    def compute(self):
        a, b = self.vec("a"), self.vec("b")
        self.put("c", (a[0] + b[0], a[1] + b[1], a[2] + b[2]))


def test_get_and_set_agree_for_runs_and_scattered_value_references():
    """set_real/get_real take a list slice for a run vr, vr+1, … and a loop otherwise:
    both give the same values, and a run past the last variable or a values list of
    another length never resizes the variable list."""
    s = make_slave(Block)
    ix = s.index
    a = [ix[f"a[{k}]"] for k in (1, 2, 3)]
    b = [ix[f"b[{k}]"] for k in (1, 2, 3)]
    c = [ix[f"c[{k}]"] for k in (1, 2, 3)]
    assert a + b == list(range(a[0], a[0] + 6))           # one run of six
    n = len(s.v)
    s.set_real(a + b, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0])     # run: slice assignment
    assert s.get_real(c) == [5.0, 7.0, 9.0]
    s.set_real([b[2], a[0], b[0]], [-1.0, -2.0, -3.0])    # scattered: loop
    assert s.get_real(a + b) == [-2.0, 2.0, 3.0, -3.0, 5.0, -1.0]
    assert s.get_real([c[2], c[0]]) == [2.0, -5.0]
    assert s.get_real(list(reversed(c))) == [2.0, 7.0, -5.0]
    with pytest.raises(IndexError):                       # past the end: as a plain list would
        s.get_real([n - 1, n])
    s.set_real(a, [7.0, 8.0])                             # fewer values than references: loop, no resize
    assert len(s.v) == n and s.get_real(a) == [7.0, 8.0, 3.0]


def test_put_writes_vectors_and_scalars_in_place():
    """put() writes a 3-tuple as one slice, converts other sequences to floats, and never
    changes the number of variables (a wrong length fails as indexing would)."""
    s = make_slave(Block)
    n = len(s.v)
    s.put("c", (1.0, 2.0, 3.0))
    assert s.vec("c") == (1.0, 2.0, 3.0)
    s.put("c", [4, 5, 6])
    assert s.vec("c") == (4.0, 5.0, 6.0) and all(type(x) is float for x in s.vec("c"))
    with pytest.raises(IndexError):
        s.put("c", (1.0, 2.0))
    assert len(s.v) == n


class Scattered(PortSlave):
    """Outputs in the order c, s, d, with an input between s and d: c and s are consecutive, d is not."""
    PORTS = (vector("c", "output", "m", "c", (0.0, 0.0, 0.0))
             + scalar("s", "output", "m", "s", 0.0)
             + vector("u", "input", "m", "u", (7.0, 8.0, 9.0))
             + vector("d", "output", "m", "d", (0.0, 0.0, 0.0)))
    MODEL_DESCRIPTION = "test scattered outputs"


def test_put_block_writes_consecutive_ports_in_one_slice_and_others_one_by_one():
    """put_block() equals one put() per name: one slice for consecutive ports and a tuple of
    the right length; per name otherwise (ports apart, a list, a wrong length fails as put())."""
    s = make_slave(Scattered)
    n = len(s.v)
    s.put_block(("c", "s"), (1.0, 2.0, 3.0, 4.0))
    assert s._block_ix[("c", "s")] == slice(s.index["c[1]"], s.index["s"] + 1)
    assert s.vec("c") == (1.0, 2.0, 3.0) and s.v[s.index["s"]] == 4.0
    s.put_block(("s", "d"), (5.0, 6.0, 7.0, 8.0))              # not consecutive: u lies between
    assert s._block_ix[("s", "d")] is None
    assert s.v[s.index["s"]] == 5.0 and s.vec("d") == (6.0, 7.0, 8.0) and s.vec("u") == (7.0, 8.0, 9.0)
    s.put_block(("c", "s"), [1, 2, 3, 4])                       # a list: per name, as floats
    assert s.vec("c") == (1.0, 2.0, 3.0) and all(type(x) is float for x in s.vec("c"))
    with pytest.raises(IndexError):
        s.put_block(("c", "s"), (1.0, 2.0, 3.0))                # one value short
    assert len(s.v) == n
