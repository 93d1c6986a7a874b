"""The expansion inside TreeRing: the products f^alpha of the updates over packed monomials, and the folding of
exact coefficients with disturbance moments into high-precision numbers.

Takes a shape's updates (sparse polynomials over a SymPy ring: exponent tuple -> rational); gives f^alpha as
a dict from packed monomials (`_Packing`: one integer per exponent tuple) to integers, with the common
denominator apart (`_Powers`, `_ShapePowers` for the central form's two sets of updates), and `_Folder`,
which folds coefficient, disturbance moment and constants into one mpmath number exactly as mpf arithmetic
would. `treering.complete` drives them.
"""
from __future__ import annotations

import array
import math
import sys
from typing import Callable, Dict, Tuple

import mpmath
from mpmath import libmp

# A folded coefficient smaller than this fraction of the magnitudes that produced it is a cancellation to 0.
CANCELLATION = mpmath.mpf(10) ** -35


class _Packing:
    """Exponent tuples as one integer: exponent k in bytes [k*size, (k+1)*size) in the machine's order, so that a
    monomial product is an integer addition (no tuple built, one small hash) and no field carries into the next.

    The field size holds every exponent that a product expands (`for_expansion`): an expanded moment has
    degree at most `degree`, so an exponent of f^alpha is at most degree * (the largest exponent of any update).
    Whole bytes of a machine type, so that packing and unpacking are array conversions, not loops."""

    CODES = {1: "B", 2: "H", 4: "I", 8: "Q"}

    def __init__(self, n_generators: int, size: int, largest: int = 1):
        self.n, self.size, self.code = n_generators, size, self.CODES[size]
        self.length = n_generators * size
        # the highest degree of a moment whose expansion the fields hold
        self.max_degree = ((1 << (8 * size)) - 1) // max(largest, 1)

    @classmethod
    def for_expansion(cls, n_generators: int, update_sets, degree: int) -> "_Packing":
        """Fields for the expansion of moments up to `degree`, at most 8 bytes each (then `max_degree` is
        the limit, far above any expansion that fits in memory)."""
        largest = max((max(monomial, default=0) for updates in update_sets for update in updates
                       for monomial in update.keys()), default=1)
        bits = (max(degree, 1) * max(largest, 1)).bit_length()
        size = next((size for size in cls.CODES if 8 * size > bits), max(cls.CODES))
        return cls(n_generators, size, largest)

    def pack(self, exponents: Tuple[int, ...]) -> int:
        return int.from_bytes(array.array(self.code, exponents).tobytes(), sys.byteorder)

    def mask(self, fields) -> int:
        """The packed integer whose `fields` are all ones (the others 0): packed & mask keeps those fields."""
        keep = set(fields)
        ones = (1 << (8 * self.size)) - 1
        return self.pack(tuple(ones if k in keep else 0 for k in range(self.n)))

    def unpack(self, packed: int) -> Tuple[int, ...]:
        return tuple(memoryview(packed.to_bytes(self.length, sys.byteorder)).cast(self.code))


class _Powers:
    """f^alpha, memoised: f^alpha = f^(alpha - e_i) * f_i, with i the last variable in alpha.

    Each update is kept as an integer polynomial g_i = D_i * f_i (a plain dict, packed exponents -> int, see
    _Packing), so the inner loop adds and multiplies Python ints instead of building tuples and rationals;
    `denominator(alpha)` is prod D_i^alpha_i. The products visit monomials in the same order as
    `PolyElement.__mul__`, so sums downstream are unchanged.
    """

    def __init__(self, updates, packing: _Packing, check: Callable[[], None] = lambda: None):
        self.check = check    # called after every multiplication: one moment's expansion can be huge
        self.denominators = []
        self.updates = []
        for update in updates:
            scale = 1
            for coefficient in update.values():
                scale = scale * int(coefficient.denominator) // math.gcd(scale, int(coefficient.denominator))
            self.denominators.append(scale)
            self.updates.append([(packing.pack(monomial), int(c.numerator) * (scale // int(c.denominator)))
                                 for monomial, c in update.items()])
        self.cache = {tuple(0 for _ in updates): {0: 1}}

    def denominator(self, alpha: Tuple[int, ...]) -> int:
        result = 1
        for scale, e in zip(self.denominators, alpha):
            if e and scale != 1:
                result *= scale ** e
        return result

    def __call__(self, alpha: Tuple[int, ...]) -> Dict[int, int]:
        chain = []
        current = alpha
        while current not in self.cache:
            i = max(k for k, e in enumerate(current) if e)
            chain.append(i)
            current = current[:i] + (current[i] - 1,) + current[i + 1:]
        value = self.cache[current]
        for i in reversed(chain):
            current = current[:i] + (current[i] + 1,) + current[i + 1:]
            value = self._multiply(value, self.updates[i])
            self.cache[current] = value
            self.check()
        return value

    @staticmethod
    def _multiply(left: Dict[int, int], right) -> Dict[int, int]:
        product: Dict[int, int] = {}
        get = product.get
        for exp1, v1 in left.items():
            for exp2, v2 in right:
                exp = exp1 + exp2
                product[exp] = get(exp, 0) + v1 * v2
        for exp in [exp for exp, v in product.items() if not v]:
            del product[exp]
        return product


class _Folder:
    """Folds exact rational coefficients, disturbance moments and constants into one high-precision number.

    Works on mpmath's raw (sign, mantissa, exponent, bitcount) tuples with exactly the operations, precision
    and rounding that mpf arithmetic would use, so every folded coefficient is bit for bit the same as
    `mpf(p) / q * d * c**e`; products are cached because few distinct (coefficient, moment) pairs recur.
    """

    def __init__(self, constants):
        self.prec, self.rounding = mpmath.mp._prec_rounding   # what the mpf operators read, e.g. [169, 'n']
        self.constants = [c._mpf_ for c in constants]
        self.cancellation = CANCELLATION._mpf_
        self.cache: Dict[tuple, tuple] = {}

    def product(self, numerator: int, denominator: int, disturbance, constant_powers) -> tuple:
        key = (numerator, denominator, disturbance, constant_powers)
        found = self.cache.get(key)
        if found is None:
            prec, rnd = self.prec, self.rounding
            g = math.gcd(numerator, denominator)
            p, q = numerator // g, denominator // g
            value = libmp.mpf_div(libmp.mpf_pos(libmp.from_int(p), prec, rnd), libmp.from_int(q), prec, rnd)
            value = libmp.mpf_mul(value, disturbance, prec, rnd)
            for k, e in enumerate(constant_powers):
                if e:
                    value = libmp.mpf_mul(value, libmp.mpf_pow_int(self.constants[k], e, prec, rnd), prec, rnd)
            found = self.cache[key] = (value, libmp.mpf_abs(value, prec, rnd))
        return found

    def significant(self, value, magnitude) -> bool:
        """|value| > magnitude * CANCELLATION: otherwise the sum cancelled to (numerically) zero."""
        prec, rnd = self.prec, self.rounding
        return libmp.mpf_gt(libmp.mpf_abs(value, prec, rnd), libmp.mpf_mul(magnitude, self.cancellation, prec, rnd))


class _ShapePowers:
    """Moments of order 1 expand `mean_updates`, every other one `updates` (the central form)."""

    def __init__(self, shape, packing: _Packing, check: Callable[[], None]):
        self.general = _Powers(shape.updates, packing, check)
        self.means = _Powers(shape.mean_updates, packing, check)

    def _pick(self, alpha):
        return self.means if sum(alpha) == 1 else self.general

    def denominator(self, alpha):
        return self._pick(alpha).denominator(alpha)

    def __call__(self, alpha):
        return self._pick(alpha)(alpha)
