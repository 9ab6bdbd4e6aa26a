"""Writes engine/src/fastmath_table.h: 1/c and ln c for the centre c of each of the 128
intervals of [1, 2) that fast_log (fastmath.h) splits its argument into.

    python3 engine/tools/log_table.py > engine/src/fastmath_table.h

The table is a compile-time constant so that the compiler knows no store in the force loop
can change it (it then turns the loop into vector code). ln c is taken as -ln(1/c) of the
stored, rounded 1/c, so that m * (1/c) = 1 + r holds for the value in the table.
"""

import math

BITS = 7


def main() -> None:
    n = 1 << BITS
    inv = [1.0 / (1.0 + (k + 0.5) / n) for k in range(n)]
    logs = [-math.log(v) for v in inv]
    print("/* fastmath_table.h: written by engine/tools/log_table.py; do not edit. */")
    print(f"#define FASTMATH_LOG_BITS {BITS}")
    print("#define FASTMATH_LOG_INTERVALS (1 << FASTMATH_LOG_BITS)")
    for name, values in (("fastmath_inv_centre", inv), ("fastmath_log_centre", logs)):
        print(f"static const double {name}[FASTMATH_LOG_INTERVALS] __attribute__((unused)) = {{")
        for k in range(0, n, 4):
            print("    " + " ".join(f"{float.hex(v)}," for v in values[k : k + 4]))
        print("};")


if __name__ == "__main__":
    main()
