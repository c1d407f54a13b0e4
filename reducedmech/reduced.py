"""Partial reduced mechanisms: reduction factors, reduced inertias and reduced moments.

Vocabulary (Voloder & Kljuno 2018; docs/method.md sections 3-6). For each driver ``q``, the
*partial reduced mechanism* ``q`` is the mechanism with every other driver blocked:

- ``mu_q``: the free scale of partial mechanism ``q`` (the paper takes 1); no physical
  result depends on it.
- ``mu_{j,q} = mu_q * K[j,q]``: the reduction factor of body ``j`` (eq. 3, 24), with
  ``K[j,q] = d(phi_j)/d(phi_q)`` the angular influence coefficient.
- ``J*_q = mu_q^2 M_qq``: the reduced moment of inertia (eq. 47-48, in the pole-free form
  that also holds for translating members, cf. eq. 80), with the generalized mass matrix
  ``M_qr = sum_j m_j dr_Cj/dphi_q . dr_Cj/dphi_r + J_Cj K[j,q] K[j,r]``.
- ``J*_{q,r} = mu_q mu_r M_qr``: the mixed reduced moment of inertia, dropped by eq. (49).
- ``M*_ext,q = mu_q Q_q``: the reduced moment of the external forces (eq. 32-33, 40).
- ``M*_in,omega,q = -mu_q sum_j (m_j a^omega_Cj . dr_Cj/dphi_q + J_Cj eps^omega_j K[j,q])``:
  the reduced moment of the primary inertial forces (eq. 34, 46).
- ``eps_q = mu_q (M*_ext,q + M*_in,omega,q) / J*_q``: the paper's decoupled eq. (53),
  exact only where the mixed terms vanish.
- The exact accelerations solve ``sum_r J*_{q,r} eps_r / mu_r = M*_ext,q + M*_in,omega,q``
  (eq. 41-46 without the step of eq. 49).
"""

import sympy as sp

from .quantities import Kind, Quantity

__all__ = ["reduce_partials", "symmetric_solve"]


def reduce_partials(program, drivers, mu, M, Q, Qin):
    """Assign the partial reduced mechanisms' quantities in ``program``.

    Parameters
    ----------
    drivers : sequence of str
        Driver names, the partial mechanisms' labels.
    mu : sequence of sympy.Symbol
        The free scales ``mu_q``.
    M : sympy.Matrix
        Generalized mass matrix in driver coordinates (``s x s``), entries as symbols.
    Q, Qin : sequence
        Generalized external and primary inertial forces.

    Returns
    -------
    dict
        ``Jstar``, ``Mext``, ``Min``, ``eps53`` (lists over drivers), ``Jmix`` (dict
        ``(q, r) -> symbol`` for ``q < r``), ``coupling`` (dict ``(q, r)`` -> ratio
        ``|M_qr| / sqrt(M_qq M_rr)``).
    """
    s = len(drivers)
    out = {"Jstar": [], "Mext": [], "Min": [], "eps53": [], "Jmix": {}, "coupling": {}}
    for q, name in enumerate(drivers):
        jstar = program.assign(Quantity(Kind.JSTAR, driver=name), mu[q] ** 2 * M[q, q], force=True)  # eq. (47)-(48)
        mext = program.assign(Quantity(Kind.MEXT, driver=name), mu[q] * Q[q])  # eq. (32)-(33)
        mint = program.assign(Quantity(Kind.MIN, driver=name), mu[q] * Qin[q])  # eq. (34), (46)
        out["Jstar"].append(jstar)
        out["Mext"].append(mext)
        out["Min"].append(mint)
        # eq. (53)
        out["eps53"].append(program.assign(Quantity(Kind.EPS53, driver=name), mu[q] * (mext + mint) / jstar))
    for q in range(s):
        for r in range(q + 1, s):
            key = (drivers[q], drivers[r])
            out["Jmix"][key] = program.assign(Quantity(Kind.JMIX, driver=drivers[q], other=drivers[r]),
                                              mu[q] * mu[r] * M[q, r])
            out["coupling"][key] = program.assign(
                Quantity(Kind.COUPLING, driver=drivers[q], other=drivers[r]),
                sp.Abs(M[q, r]) / sp.sqrt(M[q, q] * M[r, r])
            )
    return out


def symmetric_solve(program, M, b, drivers, coords):
    """Closed-form solve of the small symmetric system ``M x = b`` (adjugate over
    determinant), assigned in ``program``. Returns the solution symbols (the drivers'
    accelerations, :attr:`Kind.ACC`) and the determinant's symbol (zero: the drivers
    carry no inertia)."""
    s = M.shape[0]

    def acc(i):
        return Quantity(Kind.ACC, driver=drivers[i], coordinate=drivers[i], label=coords[i].name)

    if s == 1:
        det = program.assign(Quantity(Kind.MASS_DET), M[0, 0], force=True)
        inv = program.assign(Quantity(Kind.MASS_INVERSE), 1 / det)
        return [program.assign(acc(0), b[0] * inv)], det
    det = program.assign(Quantity(Kind.MASS_DET), M.det(method="berkowitz"), force=True)
    # The determinant of the equilibrated matrix D M D, D = diag(M_qq^-1/2): near 0 the
    # solve loses digits (near a dead centre M = T^T M_abs T squares the conditioning).
    program.assign(Quantity(Kind.MASS_RDET), det / sp.Mul(*[M[q, q] for q in range(s)]), force=True)
    inv = program.assign(Quantity(Kind.MASS_INVERSE), 1 / det)
    adj = M.adjugate()
    sol = adj * sp.Matrix(b)
    return [program.assign(acc(i), sol[i] * inv) for i in range(s)], det
