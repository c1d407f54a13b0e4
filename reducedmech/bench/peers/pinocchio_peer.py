"""Peer: Pinocchio (``import pinocchio as pin``) ``constraintDynamics`` on the paper
five-bar.

The five-bar is cut at D into two kinematic chains of ``JointModelRZ`` joints (revolute
about z), in this joint (and velocity) order:

* ``A`` (ground -> crank, ``q = phi1``), ``B`` (crank -> rod, ``q = phi_rod - phi1``);
* ``H`` (ground -> rocker, ``q = phi4``), ``E`` (rocker -> beam, ``q = phi_beam - phi4``),
  the beam's frame at E with its x axis along D -> E, so D is at ``(-4L, 0)`` in it.

A ``RigidConstraintModel`` ``CONTACT_3D`` (a point coincidence: a revolute pair in the
plane) joins the rod's end D to the beam's end D. Its z row is identically zero in the
plane, so the KKT system is rank-deficient and ``constraintDynamics`` needs the proximal
regularisation ``mu > 0`` with a few iterations; with the default ``ProximalSettings``
(``mu = 0``) it gives NaN. A ``CONTACT_6D`` would also lock the relative rotation at D,
which is wrong for a pin joint.

Inertias: crank and rocker zero mass with ``Izz`` about their pivots, the rod exactly
massless (zero inertia: the constrained KKT matrix is still regular), the beam ``m3`` at
``(-2L, 0)`` with ``JC3``. Loads ``tau = [M1, 0, M4, 0]``. The driver accelerations are the
accelerations of joints A and H: ``eps1 = a[0]``, ``eps4 = a[2]``. The joint velocities of
B and E need the dependent rates, from a (vectorised) velocity analysis of the loop.
"""

import time

import numpy as np

from ._common import as_states, dependent_rates, parameters

NAME = "pinocchio"
VARIANTS = ("prox",)


def available():
    try:
        import pinocchio as pin
    except Exception as exc:  # noqa: BLE001
        return False, f"pinocchio does not import: {exc!r}"
    return True, f"pin (pinocchio) {pin.__version__}"


class Model:
    pass


def build(params=None, variant="prox", *, mu=1e-8, max_iter=10, accuracy=1e-12, rod_mass=0.0):
    """Build the Pinocchio model and its loop constraint. ``mu``, ``max_iter``,
    ``accuracy``: the ``ProximalSettings``; ``mu=0`` reproduces the default settings."""
    import pinocchio as pin

    t0 = time.perf_counter()
    p = parameters(params)
    L = p["L"]
    I3 = np.eye(3)
    rz = pin.JointModelRZ
    m = pin.Model()
    jA = m.addJoint(0, rz(), pin.SE3(I3, np.zeros(3)), "A")
    m.appendBodyToJoint(jA, pin.Inertia(0.0, np.zeros(3), np.diag([0.0, 0.0, p["J1A"]])), pin.SE3.Identity())
    jB = m.addJoint(jA, rz(), pin.SE3(I3, np.array([3 * L, 0.0, 0.0])), "B")
    if rod_mass:
        rod_J = rod_mass * (4 * L) ** 2 / 12
        m.appendBodyToJoint(jB, pin.Inertia(rod_mass, np.array([2 * L, 0.0, 0.0]), np.diag([0.0, rod_J, rod_J])),
                            pin.SE3.Identity())
    jH = m.addJoint(0, rz(), pin.SE3(I3, np.array([8 * L, -L, 0.0])), "H")
    m.appendBodyToJoint(jH, pin.Inertia(0.0, np.zeros(3), np.diag([0.0, 0.0, p["J4H"]])), pin.SE3.Identity())
    jE = m.addJoint(jH, rz(), pin.SE3(I3, np.array([4 * L, 0.0, 0.0])), "E")
    m.appendBodyToJoint(jE, pin.Inertia(p["m3"], np.array([-2 * L, 0.0, 0.0]),
                                        np.diag([p["JC3"], p["JC3"], p["JC3"]])), pin.SE3.Identity())
    m.gravity = pin.Motion.Zero()
    cm = pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, m, jB, pin.SE3(I3, np.array([4 * L, 0.0, 0.0])),
                                  jE, pin.SE3(I3, np.array([-4 * L, 0.0, 0.0])), pin.ReferenceFrame.LOCAL)
    models = pin.StdVec_RigidConstraintModel()
    models.append(cm)
    data = m.createData()
    datas = pin.StdVec_RigidConstraintData()
    datas.append(cm.createData())
    pin.initConstraintDynamics(m, data, models, datas)
    model = Model()
    model.pin, model.model, model.data = pin, m, data
    model.cmodels, model.cdatas = models, datas
    model.prox = pin.ProximalSettings(accuracy, mu, max_iter)
    model.tau = np.array([p["M1"], 0.0, p["M4"], 0.0])
    model.L = L
    model.idx = (m.joints[jA].idx_v, m.joints[jH].idx_v)
    model.build_seconds = time.perf_counter() - t0
    model.notes = (f"two RZ chains (A-crank-rod, H-rocker-beam) closed at D by RigidConstraintModel CONTACT_3D; "
                   f"constraintDynamics with ProximalSettings(accuracy={accuracy:g}, mu={mu:g}, "
                   f"max_iter={max_iter}) (default settings, mu=0: NaN, the z row of the planar contact is "
                   f"empty); rod {'massless' if not rod_mass else f'mass {rod_mass:g}'}, crank and rocker "
                   f"zero mass with pivot inertias; dependent rates from a velocity analysis; Python loop "
                   f"over the states (no batched call in the bindings)")
    return model


def _qv(model, states):
    s = as_states(states)
    w2, w3 = dependent_rates(s, model.L)
    q = np.stack([s[:, 0], s[:, 2] - s[:, 0], s[:, 1], s[:, 3] - s[:, 1]], axis=1)
    v = np.stack([s[:, 4], w2 - s[:, 4], s[:, 5], w3 - s[:, 5]], axis=1)
    return q, v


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
