"""Peers of reducedmech for the benchmark: the same paper five-bar's driver accelerations by
other tools (SymPy's KanesMethod, Pinocchio, MuJoCo).

Each module has ``NAME``, ``VARIANTS``, ``available() -> (bool, reason)``,
``build(params=None, variant=...)`` (a model with ``build_seconds`` and ``notes``) and
``accelerations(model, states) -> (n, 2)`` for ``(n, 6)`` states ``[phi1, phi4, phi_rod,
phi_beam, omega1, omega4]``; also ``accelerations_single(model, state)`` (one state per
call). The peers' packages are imported only inside those functions, so importing this
package needs none of them (numpy only). See README.md beside this file.
"""

import importlib

PEERS = ("sympy_mechanics", "pinocchio_peer", "mujoco_peer")


def load(name):
    """The peer module ``name`` (one of :data:`PEERS`)."""
    if name not in PEERS:
        raise ValueError(f"unknown peer {name!r}; peers: {', '.join(PEERS)}")
    return importlib.import_module(f"{__name__}.{name}")


def available():
    """``{name: (ok, reason)}`` for every peer."""
    return {name: load(name).available() for name in PEERS}
