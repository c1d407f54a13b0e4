"""Peer: MuJoCo forward dynamics of the paper five-bar.

A kinematic tree of hinge joints about z (MJCF) closed by an equality ``connect``
constraint between two sites (a ball joint outside the tree: in the plane, the pin):

* topology ``"D"`` (the obvious cut): chains A-crank-rod and H-rocker-beam, connected at D;
* topology ``"E"``: chains A-crank-rod-beam and H-rocker, connected at E (the tiny-mass
  rod is then inside the tree, carrying the beam, and not one of the two constrained
  bodies).

MuJoCo cannot have exactly massless moving bodies: the rod gets ``1e-9`` kg (and a matching
tiny inertia); the crank and the rocker get a tiny mass at their pivots (no effect: fixed
pivot, no gravity) with their pivot inertias about z. Gravity off. Only forward dynamics is
called: ``qpos``, ``qvel`` (dependent rates from a velocity analysis), ``qfrc_applied =
M1, M4`` on the crank and rocker hinges, ``mj_forward``, and ``qacc`` of those two hinges.

Constraints in MuJoCo are soft: the equality's impedance ``d`` (``solimp``) sets the
regulariser ``R = (1 - d) / d * diagApprox``, so the loop is never exactly closed in
acceleration. Settings: ``"default"`` (``solimp = 0.9 0.95 0.001 0.5 2``, ``solref = 0.02
1``) and ``"stiff"`` (``solimp = 0.9999 0.9999 0.001 0.5 2``, MuJoCo's cap on ``d``).

Measured (paper pose, relative error eps1 / eps4): topology D 8.1 / 7e-9 at both settings
(the connect's regulariser scales with the tiny rod's inverse weight, so along the rod the
loop is not closed and the crank runs almost free); topology E 2.6e-2 / 0.91 at default,
2.4e-5 / 8.3e-4 stiff.

Batched evaluation: ``mujoco.batch.Batch(model, nsim, nthread).forward()`` where the
installed MuJoCo has it (4.x), else a Python loop over ``mj_forward``.
"""

import time

import numpy as np

from ._common import as_states, dependent_rates, parameters

NAME = "mujoco"
VARIANTS = ("D-default", "D-stiff", "E-default", "E-stiff")

SOLIMP = {"default": "0.9 0.95 0.001 0.5 2", "stiff": "0.9999 0.9999 0.001 0.5 2"}
SOLREF = "0.02 1"
TINY = 1e-9


def available():
    try:
        import mujoco
    except Exception as exc:  # noqa: BLE001
        return False, f"mujoco does not import: {exc!r}"
    v = tuple(int(x) for x in mujoco.__version__.split(".")[:2])
    if v < (3, 7):
        return False, (f"mujoco {mujoco.__version__}: versions before 3.7 drop the velocity-product term of "
                       f"loop (connect) constraints")
    return True, f"mujoco {mujoco.__version__}"


def mjcf(params=None, topology="D", setting="default", tiny=TINY):
    """The MJCF text of the five-bar."""
    p = parameters(params)
    L, J1, J4, m3, JC3 = p["L"], p["J1A"], p["J4H"], p["m3"], p["JC3"]
    Jrod = max(tiny * (4 * L) ** 2 / 12, 1e-14)
    f = lambda x: repr(float(x))  # noqa: E731
    crank = f'<inertial pos="0 0 0" mass="{f(tiny)}" diaginertia="{f(J1 / 2)} {f(J1 / 2)} {f(J1)}"/>'
    rod = f'<inertial pos="{f(2 * L)} 0 0" mass="{f(tiny)}" diaginertia="{f(Jrod)} {f(Jrod)} {f(Jrod)}"/>'
    rocker = f'<inertial pos="0 0 0" mass="{f(tiny)}" diaginertia="{f(J4 / 2)} {f(J4 / 2)} {f(J4)}"/>'

    def beam(x):
        return f'<inertial pos="{f(x)} 0 0" mass="{f(m3)}" diaginertia="{f(JC3 / 2)} {f(JC3 / 2)} {f(JC3)}"/>'

    hinge = 'type="hinge" axis="0 0 1"'
    if topology == "D":
        tree = f"""
    <body name="crank" pos="0 0 0">
      <joint name="A" {hinge}/>
      {crank}
      <body name="rod" pos="{f(3 * L)} 0 0">
        <joint name="B" {hinge}/>
        {rod}
        <site name="D_rod" pos="{f(4 * L)} 0 0"/>
      </body>
    </body>
    <body name="rocker" pos="{f(8 * L)} {f(-L)} 0">
      <joint name="H" {hinge}/>
      {rocker}
      <body name="beam" pos="{f(4 * L)} 0 0">
        <joint name="E" {hinge}/>
        {beam(-2 * L)}
        <site name="D_beam" pos="{f(-4 * L)} 0 0"/>
      </body>
    </body>"""
        sites = ("D_rod", "D_beam")
    elif topology == "E":
        tree = f"""
    <body name="crank" pos="0 0 0">
      <joint name="A" {hinge}/>
      {crank}
      <body name="rod" pos="{f(3 * L)} 0 0">
        <joint name="B" {hinge}/>
        {rod}
        <body name="beam" pos="{f(4 * L)} 0 0">
          <joint name="D" {hinge}/>
          {beam(2 * L)}
          <site name="E_beam" pos="{f(4 * L)} 0 0"/>
        </body>
      </body>
    </body>
    <body name="rocker" pos="{f(8 * L)} {f(-L)} 0">
      <joint name="H" {hinge}/>
      {rocker}
      <site name="E_rocker" pos="{f(4 * L)} 0 0"/>
    </body>"""
        sites = ("E_beam", "E_rocker")
    else:
        raise ValueError(f"topology must be 'D' or 'E', got {topology!r}")
    return f"""<mujoco model="paper_fivebar_{topology}">
  <compiler angle="radian"/>
  <option gravity="0 0 0" timestep="0.001"/>
  <worldbody>{tree}
  </worldbody>
  <equality>
    <connect name="loop" site1="{sites[0]}" site2="{sites[1]}" solref="{SOLREF}" solimp="{SOLIMP[setting]}"/>
  </equality>
</mujoco>
"""


class Model:
    pass


def build(params=None, variant="D-default", *, nthread=0, tiny=TINY, rod_invweight=None):
    """Compile the MJCF. ``variant``: ``"<topology>-<setting>"``, topology ``D`` or ``E``,
    setting ``default`` or ``stiff``. ``nthread``: threads of the batched forward (0: all).

    ``rod_invweight``: an experiment, not a setting of MuJoCo's XML: overwrite the rod's
    translational ``body_invweight0`` after compiling. MuJoCo scales the connect's
    regulariser by the two bodies' inverse weights, and the tiny rod's (~2.5e8 with
    ``tiny = 1e-9``) makes the D-topology loop all but free along the rod; a value near the
    beam's (0.072) brings topology D to the accuracy of topology E."""
    import mujoco

    topology, setting = variant.split("-")
    t0 = time.perf_counter()
    p = parameters(params)
    xml = mjcf(p, topology, setting, tiny)
    m = mujoco.MjModel.from_xml_string(xml)
    if rod_invweight is not None:
        m.body_invweight0[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "rod"), 0] = rod_invweight
    d = mujoco.MjData(m)
    model = Model()
    model.mj, model.m, model.d, model.xml = mujoco, m, d, xml
    model.variant, model.topology, model.setting = variant, topology, setting
    model.L = p["L"]
    names = ("A", "B", "H", "E") if topology == "D" else ("A", "B", "D", "H")
    model.dof = {n: int(m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]) for n in names}
    model.qadr = {n: int(m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)]) for n in names}
    qfrc = np.zeros(m.nv)
    qfrc[model.dof["A"]], qfrc[model.dof["H"]] = p["M1"], p["M4"]
    model.qfrc = qfrc
    model.nthread = nthread
    try:
        from mujoco.batch import Batch
    except Exception:  # noqa: BLE001 - older MuJoCo: the Python loop
        Batch = None
    model.Batch = Batch
    model._batches = {}
    model.build_seconds = time.perf_counter() - t0
    model.notes = (f"MJCF tree of z hinges, equality connect between sites at {topology} "
                   f"(solref {SOLREF}, solimp {SOLIMP[setting]}); rod mass {tiny:g} kg (no massless bodies), "
                   f"crank/rocker tiny mass at the pivot with their pivot inertias; gravity off; qfrc_applied "
                   f"for M1, M4; dependent rates from a velocity analysis; "
                   + ("mujoco.batch.Batch.forward" if Batch else "Python loop of mj_forward")
                   + f", nthread={nthread or 'all'}")
    if rod_invweight is not None:
        model.notes += f"; rod body_invweight0 overwritten with {rod_invweight:g}"
    return model


def _qv(model, states):
    s = as_states(states)
    p1, p4, p2, p3, w1, w4 = s.T
    w2, w3 = dependent_rates(s, model.L)
    n, nv = len(s), model.m.nv
    q, v = np.zeros((n, nv)), np.zeros((n, nv))
    if model.topology == "D":
        rel = {"A": (p1, w1), "B": (p2 - p1, w2 - w1), "H": (p4, w4), "E": (p3 - p4, w3 - w4)}
    else:
        rel = {"A": (p1, w1), "B": (p2 - p1, w2 - w1), "D": (p3 - p2, w3 - w2), "H": (p4, w4)}
    for name, (qq, vv) in rel.items():
        q[:, model.qadr[name]] = qq
        v[:, model.dof[name]] = vv
    return q, v


def _batch(model, n):
    b = model._batches.get(n)
    if b is None:
        b = model.Batch(model.m, n, model.nthread)
        b.bind("qfrc_applied")[:] = model.qfrc
        b.bind("qacc")  # bind the output before the first call (bound later it reads zero once)
        model._batches[n] = b
    return b


def accelerations(model, states):
    """Driver accelerations ``(n, 2)``: one batched forward over all states (thread pool),
    or the Python loop where the installed MuJoCo has no batch."""
    if model.Batch is None:
        return accelerations_loop(model, states)
    q, v = _qv(model, states)
    b = _batch(model, len(q))
    b.bind("qpos")[:] = q
    b.bind("qvel")[:] = v
    b.bind("qacc_warmstart")[:] = 0.0
    b.forward()
    qacc = b.bind("qacc")
    return np.stack([qacc[:, model.dof["A"]], qacc[:, model.dof["H"]]], axis=1)


def accelerations_loop(model, states):
    """The same by a Python loop over ``mj_forward`` on one MjData."""
    q, v = _qv(model, states)
    mj, m, d = model.mj, model.m, model.d
    d.qfrc_applied[:] = model.qfrc
    iA, iH = model.dof["A"], model.dof["H"]
    out = np.empty((len(q), 2))
    fwd = mj.mj_forward
    for k in range(len(q)):
        d.qpos[:] = q[k]
        d.qvel[:] = v[k]
        d.qacc_warmstart[:] = 0.0
        fwd(m, d)
        out[k, 0] = d.qacc[iA]
        out[k, 1] = d.qacc[iH]
    return out


def accelerations_single(model, state):
    return accelerations_loop(model, state)[0]
