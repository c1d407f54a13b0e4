"""The independent 50-digit reference of the benchmark and the test suite.

:mod:`reducedmech.reference.absolute` solves one instant of a mechanism from its spec
file in absolute coordinates with mpmath (docs/method.md section 11). It is a second
route, not a part of the derivation: it imports only mpmath and the standard library and
shares no code with the rest of the package. This package imports nothing by itself.
"""
