"""Writes engine/src/fastmath_table.h and fastmath_table.c, the tables of fast_log, fast_exp and
fast_drag_power (fastmath.h):

- ln c for the centres c = 1 + k/N, k = 0..N-1, N = 512, that fast_log rounds the mantissa of
  its argument to (c = 2 is the next binade's 1; fast_log_single needs no table);
- 2^(j/64), j = 0..63, that fast_exp scales its polynomial by;
- fast_drag_power's c^0.3435 at the centres c = 1 + k/32 of each binade 2^-200..2^20, and its
  polynomial in x/c - 1.

    python3 engine/tools/fastmath_table.py h > engine/src/fastmath_table.h
    python3 engine/tools/fastmath_table.py c > engine/src/fastmath_table.c

The header holds the sizes, the polynomial's coefficients (constants the compiler folds into
the code) and the tables' declarations; the tables themselves (some 180 KB of source) are
defined once in fastmath_table.c, so that the translation units that include fastmath.h (the
advance is compiled once per vector extension) do not each parse them. They are const objects,
so that the compiler knows no store in the force loop can change them (it then turns the loop
into vector code). ln c and c^0.3435 are the doubles nearest to them: fast_log and
fast_drag_power take r = (x - c)/c, one rounding of x/c - 1 (x - c is exact); c = 1 gives
ln c = 0 exactly, so that fast_log(1) = 0.
"""

import sys
from collections.abc import Callable
from decimal import Decimal, getcontext
from fractions import Fraction

BITS = 9  # fast_log: centres 1/512 apart
EXP_BITS = 6  # fast_exp: 2^(j/64)
DRAG_POWER = Decimal("0.3435")  # fast_drag_power: x^0.3435 = Re^0.687 for x = Re^2
DRAG_LOWEST = -200  # its binary exponents: 2^-200 <= x < 2^20
DRAG_HIGHEST = 19
DRAG_BITS = 5  # its centres: 32 to a binade
DRAG_DEGREE = 6  # its polynomial in x / centre - 1


def print_array(
    ctype: str, name: str, size: str, values: Callable[[], list[float]], literal: str, where: str
) -> None:
    """An array in the header ("h": its declaration), in the source ("c": its definition), or
    ("inline") defined in the header itself, for a few constants the compiler should see. The
    values are worked out only where they are written (the header declares most of them)."""
    if where == "h":
        print(f"extern const {ctype} {name}[{size}];")
        return
    numbers = values()
    if where == "inline":
        print(f"static const {ctype} {name}[{size}] __attribute__((unused)) = {{")
    else:
        print(f"const {ctype} {name}[{size}] = {{")
    for k in range(0, len(numbers), 4):
        print("    " + " ".join(f"{float.hex(v)}{literal}," for v in numbers[k : k + 4]))
    print("};")


def define(line: str, where: str) -> None:
    """A #define, written in the header only."""
    if where == "h":
        print(line)


def log_table(bits: int, where: str) -> None:
    """The defines and the array of the log table."""
    n = 1 << bits
    getcontext().prec = 50
    define(f"#define FASTMATH_LOG_BITS {bits}", where)
    define("#define FASTMATH_LOG_INTERVALS (1 << FASTMATH_LOG_BITS)", where)

    def logs() -> list[float]:
        return [float(Decimal(1.0 + k / n).ln()) for k in range(n)]

    print_array("double", "fastmath_log_centre", "FASTMATH_LOG_INTERVALS", logs, "", where)


def exp_table(bits: int, where: str) -> None:
    """2^(j/2^bits) for j = 0..2^bits-1, each the double nearest to the exact value (summed in
    rational arithmetic; float() of a Fraction rounds correctly)."""

    def values() -> list[float]:
        return [float(exp2_fraction(Fraction(j, 1 << bits))) for j in range(1 << bits)]

    define(f"#define FASTMATH_EXP_BITS {bits}", where)
    define("#define FASTMATH_EXP_STEPS (1 << FASTMATH_EXP_BITS)", where)
    print_array("double", "fastmath_exp2_step", "FASTMATH_EXP_STEPS", values, "", where)


def exp2_fraction(t: Fraction) -> Fraction:
    """2^t for 0 <= t < 1, as e^(t ln 2) summed to better than 1e-30."""
    ln2 = ln2_fraction()
    y, term, total = t * ln2, Fraction(1), Fraction(1)
    for k in range(1, 60):
        term = term * y / k
        total += term
    return total


def ln2_fraction() -> Fraction:
    """ln 2 = sum 1/(k 2^k) to better than 1e-30."""
    return sum((Fraction(1, k * 2**k) for k in range(1, 120)), Fraction(0))


def drag_power_table(
    p: Decimal, lowest: int, highest: int, bits: int, degree: int, where: str
) -> None:
    """x^p for x = c (1 + t), c the centre nearest to x of those with `bits` bits of mantissa
    (1 + k/2^bits, k = 0..2^bits-1, times 2^e for e = lowest..highest, and 2^(highest+1) where
    the rounding carries), t = RN((x - c)/c) as fast_drag_power takes it: the table holds
    c^p, each the double nearest to it, and (1 + t)^p is a polynomial of the given
    degree, the interpolant at the Chebyshev nodes of |t| <= 2^-(bits+1) (within a small factor
    of the best one), in 50-digit arithmetic, its coefficients rounded to doubles."""
    getcontext().prec = 50
    steps = 1 << bits

    def scale() -> list[float]:
        centres = [
            Decimal(1.0 + k / steps) * Decimal(2) ** e  # exactly
            for e in range(lowest, highest + 2)
            for k in range(steps if e <= highest else 1)
        ]
        return [float(c**p) for c in centres]

    half = Decimal(1) / (2 * steps) * Decimal("1.0001")  # |t|, and its rounding
    nodes = degree + 1
    pi = Decimal("3.14159265358979323846264338327950288419716939937510")
    ts = [cos_decimal(pi * (2 * j + 1) / (2 * nodes)) for j in range(nodes)]
    fs = [(1 + half * t) ** p for t in ts]
    # Chebyshev coefficients a_k, then the monomials of sum a_k T_k(s) (t = half s, s in [-1, 1])
    a = []
    for k in range(nodes):
        total = sum(f * chebyshev_t(k, t) for f, t in zip(fs, ts, strict=True))
        a.append(total * (1 if k else Decimal(1) / 2) * 2 / nodes)
    mono = [Decimal(0)] * nodes
    before, now = [Decimal(1)], [Decimal(0), Decimal(1)]  # T_0 and T_1 as monomials
    for k in range(nodes):
        tk = before if k == 0 else now
        for i, c in enumerate(tk):
            mono[i] += a[k] * c
        if k >= 1:  # T_(k+1) = 2 s T_k - T_(k-1)
            after = [Decimal(0)] + [2 * c for c in now]
            for i, c in enumerate(before):
                after[i] -= c
            before, now = now, after
    coefficients = [float(c / half**i) for i, c in enumerate(mono)]  # in t = half s
    define(f"#define FASTMATH_DRAG_LOWEST ({lowest})", where)
    define(f"#define FASTMATH_DRAG_HIGHEST {highest}", where)
    define(f"#define FASTMATH_DRAG_BITS {bits}", where)
    print_array(
        "double",
        "fastmath_drag_scale",
        "((FASTMATH_DRAG_HIGHEST - FASTMATH_DRAG_LOWEST + 1) << FASTMATH_DRAG_BITS) + 1",
        scale,
        "",
        where,
    )
    define(f"#define FASTMATH_DRAG_DEGREE {degree}", where)
    if where == "h":
        print_array(
            "double",
            "fastmath_drag_poly",
            "FASTMATH_DRAG_DEGREE + 1",
            lambda: coefficients,
            "",
            "inline",
        )


def cos_decimal(x: Decimal) -> Decimal:
    """cos x by its series, for |x| <= 4 (50 digits)."""
    term, total, k = Decimal(1), Decimal(1), 0
    while abs(term) > Decimal(10) ** -60:
        k += 2
        term = -term * x * x / (k * (k - 1))
        total += term
    return total


def chebyshev_t(k: int, t: Decimal) -> Decimal:
    """T_k(t) by the three-term recurrence."""
    before, now = Decimal(1), t
    if k == 0:
        return before
    for _ in range(k - 1):
        before, now = now, 2 * t * now - before
    return now


def main() -> None:
    if len(sys.argv) != 2 or sys.argv[1] not in ("h", "c"):
        sys.exit("usage: fastmath_table.py h|c  (the header or the source, on stdout)")
    where = sys.argv[1]
    print(f"/* fastmath_table.{where}: written by engine/tools/fastmath_table.py; do not edit. */")
    if where == "h":
        print("#ifndef SEDSIM_FASTMATH_TABLE_H")
        print("#define SEDSIM_FASTMATH_TABLE_H")
    else:
        print('#include "fastmath_table.h"')
    log_table(BITS, where)
    exp_table(EXP_BITS, where)
    drag_power_table(DRAG_POWER, DRAG_LOWEST, DRAG_HIGHEST, DRAG_BITS, DRAG_DEGREE, where)
    if where == "h":
        print("#endif")


if __name__ == "__main__":
    main()
