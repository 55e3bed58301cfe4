"""results.csv's attitude cells are written in one %-format call (master.output.results): they must be
the cells the f-strings gave before, f"{x:.10g}" for σ and ω and f"{x:.8g}" for the wheel torque and
h_wheel, for every kind of float, and the line the one csv.writer wrote."""
import csv
import io
import math
import random
import struct

import pytest

from master.output import results

pytestmark = pytest.mark.system

SPECIAL = [0.0, -0.0, 1.0, -1.0, 1e-300, -1e-300, 5e-324, 1.7976931348623157e308, math.inf, -math.inf,
           math.nan, 0.1, 1 / 3, 123456789.123456789, 1e16, 9.999999999e-5, 2 ** 0.5, 0, 1, -7]


def _floats(n=20000, seed=7):
    rng = random.Random(seed)
    out = list(SPECIAL)
    while len(out) < n:        # random bit patterns (every exponent) and ordinary magnitudes
        out.append(struct.unpack("<d", rng.getrandbits(64).to_bytes(8, "little"))[0])
        out.append(rng.uniform(-1.0, 1.0) * 10.0 ** rng.randint(-12, 12))
    return out


def test_attitude_cells_equal_the_f_strings():
    xs = _floats()
    for i in range(0, len(xs) - 12, 12):
        v = xs[i:i + 12]
        want = ",".join([f"{x:.10g}" for x in v[:6]] + [f"{x:.8g}" for x in v[6:]])
        assert results._ATTITUDE_CELLS % tuple(v) == want, v


def test_a_joined_row_is_the_line_csv_writer_writes():
    xs = _floats(600)
    for i in range(0, len(xs) - 12, 12):
        cells = [results.time_cell(abs(xs[i]) % 1e6 if math.isfinite(xs[i]) else 1.0),
                 results._ATTITUDE_CELLS % tuple(xs[i:i + 12]), "", f"{xs[i]:.6g}"]
        buf = io.StringIO(newline="")
        csv.writer(buf).writerow(",".join(cells).split(","))
        assert buf.getvalue() == ",".join(cells) + "\r\n"
