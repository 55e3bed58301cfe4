"""SI base-unit exponents of the unit symbols the ports use (FMI 2.0 §2.2.2 ``BaseUnit``, SSP 1.0
``ssc:BaseUnit``): the one definition the FMUs' ``UnitDefinitions`` and the SSP export's
``ssd:Units`` both write. Plain data and a parser: no FMI imports."""
import re
from typing import Mapping

#: base-unit exponents of each symbol a unit may be built from
SYMBOLS: Mapping[str, Mapping[str, int]] = {
    "m": {"m": 1}, "s": {"s": 1}, "kg": {"kg": 1}, "rad": {"rad": 1}, "A": {"A": 1}, "K": {"K": 1},
    "N": {"kg": 1, "m": 1, "s": -2}, "J": {"kg": 1, "m": 2, "s": -2}, "W": {"kg": 1, "m": 2, "s": -3},
}

_TOKEN = re.compile(r"([A-Za-z]+)(-?\d*)")


def unit_exponents(unit: str) -> dict[str, int]:
    """Base-unit exponents of a unit written as ``a.b2/c.d3`` (e.g. ``N.m.s``, ``m3/s2``, ``1/s``);
    ``{}`` for a dimensionless unit ("" or "1"). ValueError for a symbol not in :data:`SYMBOLS`."""
    out: dict[str, int] = {}
    num, _, den = unit.partition("/")
    for sign, part in ((1, num), (-1, den)):
        for tok in filter(None, part.split(".")):
            if tok == "1":
                continue
            m = _TOKEN.fullmatch(tok)
            if not m or m.group(1) not in SYMBOLS:
                raise ValueError(f"unit {unit!r}: unknown symbol {tok!r} (known: {', '.join(SYMBOLS)})")
            p = int(m.group(2) or 1) * sign
            for base, e in SYMBOLS[m.group(1)].items():
                out[base] = out.get(base, 0) + e * p
    return {k: e for k, e in out.items() if e}
