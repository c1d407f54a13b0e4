"""The independent 50-digit reference of the benchmark and the test suite.

:mod:`reducedmech.reference.absolute` solves one instant of a mechanism from its spec
file in absolute coordinates with mpmath (docs/method.md section 11). It is a second
route, not a part of the derivation: its modules (spec reading, expression evaluation,
constraint rows, loads, linear solves, the solve driver) import only mpmath, the standard
library and each other, and share no code with the rest of the package. This package
imports nothing by itself.
"""
