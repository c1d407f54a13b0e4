"""The name table: every identifier of every generated file passes through here.

Two layers keep names apart:

- :class:`NameSpace` hands out the *internal* names of the derivation's symbols. Every
  quantity asks for a readable name (``K_rod_crank``); the space returns it, or the same
  with a numeric suffix when another quantity or an input already holds it, so two
  quantities never share a SymPy symbol whatever the user named things.
- :class:`IdentifierTable` maps those symbols to identifiers of the generated code. An
  identifier never equals a keyword or builtin of C99, C++ or Python, a name of
  ``math.h`` / ``stddef.h``, a module alias (``np``, ``math``), an argument or local name
  of the generated functions' fixed parts, or a temporary (``t`` followed by digits is the
  temporaries' own namespace), and it never holds ``__`` or starts with ``_``. A name that
  would is changed deterministically (see :func:`mangle`); the generated header lists
  every parameter whose identifier differs from its spec name.

A user name is an ASCII identifier by a full match (:func:`is_identifier`); the spec
reader refuses anything else.
"""

from __future__ import annotations

import builtins
import keyword
import re
from collections.abc import Hashable, Iterable

__all__ = ["is_identifier", "mangle", "NameSpace", "IdentifierTable", "IdentifierPrinting", "RESERVED", "TEMPORARY",
           "MATH_ALIASES"]

_IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")

#: The temporaries' namespace: ``t0``, ``t1``, ... (common subexpressions).
TEMPORARY = re.compile(r"t[0-9]+")

C99_KEYWORDS = frozenset("""
auto break case char const continue default do double else enum extern float for goto if inline int long
register restrict return short signed sizeof static struct switch typedef union unsigned void volatile while
_Bool _Complex _Imaginary bool complex imaginary
""".split())

CXX_KEYWORDS = frozenset("""
alignas alignof and and_eq asm bitand bitor catch char8_t char16_t char32_t class compl concept consteval
constexpr constinit const_cast co_await co_return co_yield decltype delete dynamic_cast explicit export false
final friend import module mutable namespace new noexcept not not_eq nullptr operator or or_eq override private
protected public reinterpret_cast requires static_assert static_cast template this thread_local throw true try
typeid typename using virtual wchar_t xor xor_eq
""".split())

#: What the generated C includes (math.h, stddef.h) or may meet from the C library.
C_LIBRARY = frozenset("""
acos acosh asin asinh atan atan2 atanh cbrt ceil copysign cos cosh erf erfc exp exp2 expm1 fabs fdim floor fma
fmax fmin fmod frexp hypot ilogb ldexp lgamma llrint llround log log10 log1p log2 logb lrint lround modf nan
nearbyint nextafter nexttoward pow remainder remquo rint round scalbln scalbn sin sinh sqrt tan tanh tgamma trunc
fpclassify isfinite isinf isnan isnormal signbit isgreater isgreaterequal isless islessequal islessgreater
isunordered HUGE_VAL HUGE_VALF HUGE_VALL INFINITY NAN FP_INFINITE FP_NAN FP_NORMAL FP_SUBNORMAL FP_ZERO
FP_FAST_FMA FP_ILOGB0 FP_ILOGBNAN MATH_ERRNO MATH_ERREXCEPT math_errhandling M_PI M_E
NULL offsetof ptrdiff_t size_t wchar_t max_align_t errno EDOM ERANGE EILSEQ
main printf malloc free abs labs exit
""".split())

#: The ``math`` functions the NumPy module's one-state path calls by a module-level alias
#: ``_name`` (``from math import sin as _sin``).
MATH_ALIASES = ("atan2", "copysign", "cos", "floor", "sin", "sqrt")

#: Names the generated Python and C code use for its own arguments, locals, fields and
#: module-level constants.
GENERATED = frozenset("""
x qd qdd p t t0 dt nsteps out status batch single bad np math numpy drivers guess drivers0 qd0 traj_x traj_qd
traj_acc done n k i it st big small xmax factor prev scale resid step w q v g eps acc omega mu Jstar Mext Min
eps53 Jmix coupling phi jac dets sing K H xd tau T V power sign sign0 sign1 a2 a3 a4 v2 v3 v4 qs vs xs gdep
closes active x2 x3 x4 s2 s3 s4 s1 q_new v_new x_new acc_new flipped ok shape stage signs values
mass force gamma grad jac_x traj_xd traj_chart chart xdd work one _DEP_IS_ANGLE _MECHANISM _runtime _util _os _sys _spec
_ndarray _array _OK
mpmath NAME SPEC_HASH GENERATOR COORDINATES RATES DRIVERS DEPENDENT BODIES PARAMETERS DEFAULTS FOLDED OUTPUTS
STATUS_OK STATUS_SINGULAR STATUS_NO_INERTIA STATUS_ASSEMBLY_FAILED STATUS_BRANCH TIME_DEPENDENT SINGULAR_TOL
MASS_RDET_TOL OPERATION_COUNTS SingularPoseError AssemblyError RESIDUAL_TOL NEWTON_STOP_TOL STEP_TOL MAX_ANGLE_STEP
NEWTON_MAX_ITER BLOCK_SINGULAR_TOL ACCURACY_BOUND UNIT_ROUNDOFF AUGMENTED_ERROR_FACTOR RK4_SWITCH_COND RETURN_COND
DYAD_REACH_TOL DYAD_MARGIN_TOL solved point_pos point_vel point_acc p_stride
""".split()) | frozenset("_" + f for f in MATH_ALIASES)

PYTHON = frozenset(keyword.kwlist) | frozenset(keyword.softkwlist) | frozenset(dir(builtins))

#: Every identifier no generated quantity may take.
RESERVED = C99_KEYWORDS | CXX_KEYWORDS | C_LIBRARY | GENERATED | PYTHON


def is_identifier(name: object) -> bool:
    """Whether ``name`` is an ASCII identifier (full match: no trailing newline)."""
    return isinstance(name, str) and name.isascii() and _IDENT.fullmatch(name) is not None


def _clean(name: str) -> str:
    """Collapse runs of underscores and strip leading ones (``__x`` is reserved in C and
    C++; a leading ``_`` in C at file scope)."""
    base = re.sub(r"_{2,}", "_", name).lstrip("_")
    return base or "v"


def _blocked(name: str, reserved: frozenset[str], prefixes: tuple[str, ...]) -> bool:
    return (name in reserved or TEMPORARY.fullmatch(name) is not None
            or any(name.startswith(pre) for pre in prefixes))


def mangle(name: str, taken: Iterable[str] = (), reserved: frozenset[str] = RESERVED,
           prefixes: tuple[str, ...] = ()) -> str:
    """A safe identifier for ``name``, different from every name in ``taken``.

    The name itself when it is safe; otherwise, deterministically, its cleaned form
    (``v_`` put before a name that begins with a reserved prefix) with ``_`` appended
    until it is safe, then ``_2``, ``_3``, ... until it is free.
    """
    if not is_identifier(name):
        raise ValueError(f"not an ASCII identifier: {name!r}")
    taken = set(taken)
    cand = _clean(name)
    if any(cand.startswith(pre) for pre in prefixes):
        cand = "v_" + cand  # appending cannot free a name of the module's own prefix
    while _blocked(cand, reserved, prefixes):
        cand += "_"
    if cand not in taken:
        return cand
    sep = "" if cand.endswith("_") else "_"  # never "__"
    k = 2
    while f"{cand}{sep}{k}" in taken or _blocked(f"{cand}{sep}{k}", reserved, prefixes):
        k += 1
    return f"{cand}{sep}{k}"


class NameSpace:
    """Unique internal names for the derivation's symbols.

    ``claim(name)`` reserves a name an input already carries (a parameter, a coordinate);
    ``allocate(request, key)`` returns the requested name or a suffixed one that nothing
    else holds, the same one for the same ``key``.
    """

    def __init__(self) -> None:
        self._taken: set[str] = set()
        self._by_key: dict[Hashable, str] = {}

    def claim(self, name: str) -> None:
        self._taken.add(name)

    def __contains__(self, name: str) -> bool:
        return name in self._taken

    def allocate(self, request: str, key: Hashable | None = None) -> str:
        if key is not None and key in self._by_key:
            return self._by_key[key]
        name = request
        k = 2
        while name in self._taken:
            name = f"{request}_{k}"
            k += 1
        self._taken.add(name)
        if key is not None:
            self._by_key[key] = name
        return name


class IdentifierTable:
    """Symbol -> identifier of the generated code, injective and deterministic.

    ``prefixes`` are reserved identifier beginnings (the module's own C prefix: its
    functions and constants live there). Register in a fixed order (parameters first,
    so they keep their spec names where they can); the first to ask gets a name.
    """

    def __init__(self, reserved: frozenset[str] = RESERVED, prefixes: Iterable[str] = ()) -> None:
        self.reserved = reserved
        self.prefixes = tuple(prefixes)
        self._ident: dict[object, str] = {}
        self._used: set[str] = set()

    def add(self, symbol: object, name: str | None = None) -> str:
        """Give ``symbol`` (anything hashable with a ``.name``, or a string key with
        ``name``) its identifier, or return the one it has."""
        if symbol in self._ident:
            return self._ident[symbol]
        ident = mangle(name if name is not None else symbol.name, self._used, self.reserved, self.prefixes)  # type: ignore[attr-defined]
        self._ident[symbol] = ident
        self._used.add(ident)
        return ident

    def pin(self, symbol: object, ident: str) -> str:
        """Give ``symbol`` a name the generator itself owns (the time argument ``t``),
        exactly as given: it must be free."""
        if ident in self._used:
            raise ValueError(f"identifier {ident!r} is taken")
        self._ident[symbol] = ident
        self._used.add(ident)
        return ident

    def __getitem__(self, symbol: object) -> str:
        return self._ident[symbol]

    def __contains__(self, symbol: object) -> bool:
        return symbol in self._ident

    def get(self, symbol: object, default: str | None = None) -> str | None:
        return self._ident.get(symbol, default)

    def mapping(self) -> dict[object, str]:
        return dict(self._ident)


class IdentifierPrinting:
    """Mixin for SymPy code printers: symbols print as the identifiers of a table (a
    plain ``{symbol: identifier}`` dict set as ``identifiers``). A symbol missing from
    the table is a bug of the caller, never printed under its raw name."""

    identifiers: dict = {}

    def _print_Symbol(self, expr):  # noqa: N802 (SymPy's naming)
        try:
            return self.identifiers[expr]
        except KeyError:
            raise KeyError(f"symbol {expr} has no identifier") from None

    _print_Dummy = _print_Symbol
