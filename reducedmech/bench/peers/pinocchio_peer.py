"""Peer: Pinocchio (``import pinocchio as pin``) ``constraintDynamics`` on the paper
five-bar.

Variant ``"cut_D"``: the five-bar is cut at D into two kinematic chains of
``JointModelRZ`` joints (revolute about z), in this joint (and velocity) order:

* ``A`` (ground -> crank, ``q = phi1``), ``B`` (crank -> rod, ``q = phi_rod - phi1``);
* ``H`` (ground -> rocker, ``q = phi4``), ``E`` (rocker -> beam, ``q = phi_beam - phi4``),
  the beam's frame at E with its x axis along D -> E, so D is at ``(-4L, 0)`` in it.

A ``RigidConstraintModel`` ``CONTACT_3D`` (a point coincidence: a revolute pair in the
plane) joins the rod's end D to the beam's end D. Its z row is identically zero in the
plane, so the KKT system is rank-deficient and ``constraintDynamics`` needs the proximal
regularisation ``mu > 0`` with a few iterations; with the default ``ProximalSettings``
(``mu = 0``) it gives NaN. A ``CONTACT_6D`` would also lock the relative rotation at D,
which is wrong for a pin joint.

Inertias: crank and rocker zero mass with ``Izz`` about their pivots, the beam ``m3`` at
``(-2L, 0)`` with ``JC3``. The rod is a leaf of this tree: massless, its joint B has a zero
pivot in Pinocchio's contact Cholesky and the result is NaN whatever ``mu``; it gets a tiny
mass (1e-9 kg), which shifts the result by ~4e-7 relative (linear in that mass).

Variant ``"cut_E"``: chains A-crank-rod-beam and H-rocker, closed at E. The rod now carries
the beam, its joint pivot is regular, and it stays exactly massless: exact to rounding.

Loads ``M1`` on joint A, ``M4`` on joint H; the driver accelerations are the accelerations
of joints A and H. The relative joint velocities need the dependent rates, from a
(vectorised) velocity analysis of the loop.
"""

import time

import numpy as np

from ._common import as_states, dependent_rates, parameters

NAME = "pinocchio"
VARIANTS = ("cut_D", "cut_E")


def available():
    try:
        import pinocchio as pin
    except Exception as exc:  # noqa: BLE001
        return False, f"pinocchio does not import: {exc!r}"
    return True, f"pin (pinocchio) {pin.__version__}"


class Model:
    pass


def build(params=None, variant="cut_D", *, mu=1e-8, max_iter=10, accuracy=1e-12, rod_mass=None):
    """Build the Pinocchio model and its loop constraint.

    ``variant``: ``"cut_D"`` (the chains A-crank-rod and H-rocker-beam closed at D; the rod
    is then a leaf body and needs a tiny mass, default ``rod_mass=1e-9``: with zero mass
    its joint has a zero pivot and constraintDynamics returns NaN) or ``"cut_E"`` (chains
    A-crank-rod-beam and H-rocker closed at E; the rod carries the beam, so it can stay
    exactly massless). ``mu``, ``max_iter``, ``accuracy``: the ``ProximalSettings``;
    ``mu=0`` reproduces the default settings (NaN).
    """
    import pinocchio as pin

    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
    if rod_mass is None:
        rod_mass = 1e-9 if variant == "cut_D" else 0.0
    t0 = time.perf_counter()
    p = parameters(params)
    L = p["L"]
    I3 = np.eye(3)
    rz = pin.JointModelRZ

    def at(x, y=0.0):
        return pin.SE3(I3, np.array([x, y, 0.0]))

    def rotor(J):
        return pin.Inertia(0.0, np.zeros(3), np.diag([0.0, 0.0, J]))

    beam_inertia_at = lambda x: pin.Inertia(p["m3"], np.array([x, 0.0, 0.0]),  # noqa: E731
                                            np.diag([p["JC3"], p["JC3"], p["JC3"]]))
    m = pin.Model()
    jA = m.addJoint(0, rz(), at(0.0), "A")
    m.appendBodyToJoint(jA, rotor(p["J1A"]), pin.SE3.Identity())
    jB = m.addJoint(jA, rz(), at(3 * L), "B")
    if rod_mass:
        rod_J = rod_mass * (4 * L) ** 2 / 12
        m.appendBodyToJoint(jB, pin.Inertia(rod_mass, np.array([2 * L, 0.0, 0.0]), np.diag([0.0, rod_J, rod_J])),
                            pin.SE3.Identity())
    if variant == "cut_D":
        jH = m.addJoint(0, rz(), at(8 * L, -L), "H")
        m.appendBodyToJoint(jH, rotor(p["J4H"]), pin.SE3.Identity())
        jE = m.addJoint(jH, rz(), at(4 * L), "E")           # beam frame at E, x along D -> E
        m.appendBodyToJoint(jE, beam_inertia_at(-2 * L), pin.SE3.Identity())
        c1, c2 = (jB, at(4 * L)), (jE, at(-4 * L))          # D on the rod, D on the beam
        order = ("A", "B", "H", "E")
    else:
        jD = m.addJoint(jB, rz(), at(4 * L), "D")           # beam frame at D, x along D -> E
        m.appendBodyToJoint(jD, beam_inertia_at(2 * L), pin.SE3.Identity())
        jH = m.addJoint(0, rz(), at(8 * L, -L), "H")
        m.appendBodyToJoint(jH, rotor(p["J4H"]), pin.SE3.Identity())
        c1, c2 = (jD, at(4 * L)), (jH, at(4 * L))           # E on the beam, E on the rocker
        order = ("A", "B", "D", "H")
    m.gravity = pin.Motion.Zero()
    cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, m, c1[0], c1[1], c2[0], c2[1],
                                  pin.ReferenceFrame.LOCAL)
    models = pin.StdVec_RigidConstraintModel()
    models.append(cm)
    data = m.createData()
    datas = pin.StdVec_RigidConstraintData()
    datas.append(cm.createData())
    pin.initConstraintDynamics(m, data, models, datas)
    model = Model()
    model.variant = variant
    model.pin, model.model, model.data = pin, m, data
    model.cmodels, model.cdatas = models, datas
    model.prox = pin.ProximalSettings(accuracy, mu, max_iter)
    tau = np.zeros(4)
    tau[order.index("A")], tau[order.index("H")] = p["M1"], p["M4"]
    model.tau = tau
    model.L = L
    model.idx = (m.joints[jA].idx_v, m.joints[jH].idx_v)
    model.build_seconds = time.perf_counter() - t0
    cut = "D (A-crank-rod + H-rocker-beam)" if variant == "cut_D" else "E (A-crank-rod-beam + H-rocker)"
    model.notes = (f"two RZ chains closed at {cut} by RigidConstraintModel CONTACT_3D; constraintDynamics "
                   f"with ProximalSettings(accuracy={accuracy:g}, mu={mu:g}, max_iter={max_iter}) (mu=0, the "
                   f"default: NaN, the z row of the planar contact is empty); rod "
                   f"{'exactly massless' if not rod_mass else f'mass {rod_mass:g} kg (massless: NaN, zero pivot)'}; "
                   f"crank and rocker zero mass with pivot inertias; dependent rates from a velocity analysis; "
                   f"Python loop over the states (no batched call in the bindings)")
    return model


def _qv(model, states):
    s = as_states(states)
    p1, p4, p2, p3, w1, w4 = s.T
    w2, w3 = dependent_rates(s, model.L)
    if model.variant == "cut_D":   # joints A, B, H, E
        q = np.stack([p1, p2 - p1, p4, p3 - p4], axis=1)
        v = np.stack([w1, w2 - w1, w4, w3 - w4], axis=1)
    else:                          # joints A, B, D, H
        q = np.stack([p1, p2 - p1, p3 - p2, p4], axis=1)
        v = np.stack([w1, w2 - w1, w3 - w2, w4], axis=1)
    return np.ascontiguousarray(q), np.ascontiguousarray(v)


def accelerations(model, states):
    """Driver accelerations ``(n, 2)``: a Python loop of ``pin.constraintDynamics``."""
    q, v = _qv(model, states)
    cd = model.pin.constraintDynamics
    m, d, cm, cdat, prox, tau = model.model, model.data, model.cmodels, model.cdatas, model.prox, model.tau
    i1, i4 = model.idx
    out = np.empty((len(q), 2))
    for k in range(len(q)):
        a = cd(m, d, q[k], v[k], tau, cm, cdat, prox)
        out[k, 0] = a[i1]
        out[k, 1] = a[i4]
    return out


def accelerations_single(model, state):
    return accelerations(model, state)[0]
