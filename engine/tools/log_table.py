"""Writes engine/src/fastmath_table.h: 1/c and ln c for the centre c of each of the 128
intervals of [1, 2) that fast_log (fastmath.h) splits its argument into, and of the 32 that
fast_log_single splits it into (in single precision).

    python3 engine/tools/log_table.py > engine/src/fastmath_table.h

The table is a compile-time constant so that the compiler knows no store in the force loop
can change it (it then turns the loop into vector code). ln c is taken as -ln(1/c) of the
stored, rounded 1/c, so that m * (1/c) = 1 + r holds for the value in the table.
"""

import math
import struct

BITS = 7  # fast_log: 128 intervals
BITS_SINGLE = 5  # fast_log_single: single precision needs a shorter table and polynomial


def to_single(x: float) -> float:
    """x rounded to the nearest IEEE single."""
    return struct.unpack("f", struct.pack("f", x))[0]


def table(bits: int, single: bool) -> None:
    """The defines and the two arrays of one table: double, or single (names end in _SINGLE,
    _single; values rounded to single, ln c taken of the rounded 1/c)."""
    n = 1 << bits
    rounded = to_single if single else float
    inv = [rounded(1.0 / (1.0 + (k + 0.5) / n)) for k in range(n)]
    logs = [rounded(-math.log(v)) for v in inv]
    macro, tail = ("FASTMATH_LOG_SINGLE", "_single") if single else ("FASTMATH_LOG", "")
    ctype, literal = ("float", "f") if single else ("double", "")
    print(f"#define {macro}_BITS {bits}")
    print(f"#define {macro}_INTERVALS (1 << {macro}_BITS)")
    for name, values in (("fastmath_inv_centre", inv), ("fastmath_log_centre", logs)):
        print(f"static const {ctype} {name}{tail}[{macro}_INTERVALS] __attribute__((unused)) = {{")
        for k in range(0, n, 4):
            print("    " + " ".join(f"{float.hex(v)}{literal}," for v in values[k : k + 4]))
        print("};")


def main() -> None:
    print("/* fastmath_table.h: written by engine/tools/log_table.py; do not edit. */")
    table(BITS, single=False)
    table(BITS_SINGLE, single=True)


if __name__ == "__main__":
    main()
