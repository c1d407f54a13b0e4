"""The FMU target (docs/fmu.md): FMI 2.0 and 3.0 FMUs of every bundled example validate
with FMPy, run under FMPy's CVode to the state of reducedmech's own simulate (DOP853 at
a tight tolerance), take parameter overrides and inputs on the drivers (the moments
beyond the spec's loads, equal to the same loads in the spec), stop cleanly at the paper
five-bar's dead centre, and build deterministically."""

import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from conftest import BUNDLED, mechanism, spec_path

fmpy = pytest.importorskip("fmpy", reason="the FMU tests need FMPy (pip install fmpy)")
#: Its module fixtures are built once, on one worker (pytest-xdist, --dist loadgroup).
pytestmark = [pytest.mark.skipif(shutil.which("gcc") is None, reason="building an FMU needs gcc"),
              pytest.mark.xdist_group("fmu")]

from fmpy.validation import validate_fmu  # noqa: E402

from reducedmech.fmu import build_fmu  # noqa: E402
from reducedmech.fmu.description import Description, model_description  # noqa: E402
from reducedmech.fmu.variables import DEAD_CENTRE_TOL, Layout, Variable  # noqa: E402
from reducedmech.simulate import simulate  # noqa: E402

VERSIONS = (2, 3)
#: A short run off the dead centres: the default motions spin up fast (the four-bar's
#: crank passes 130 rad/s by 0.05 s), so a longer one is limited by the reference's own
#: accuracy, not by the FMU.
T_RUN = 0.05
#: FMPy's CVode tolerance (relative; absolute the same times the nominals, 1).
CVODE_RTOL = 1e-13
STATE_TOL = 1e-8
#: The bundled examples, a mechanism without loops and one whose loads depend on time.
EXAMPLES = [*BUNDLED, "pendulum", "fourbar_motor"]
FREE_RUNNING = [n for n in EXAMPLES if n != "paper_fivebar"]


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    """Build on demand: (name, version) -> the FMU's path."""
    folder = tmp_path_factory.mktemp("fmu")
    built = {}

    def get(name, version):
        if (name, version) not in built:
            path = folder / f"{name}_fmi{version}.fmu"
            path.write_bytes(build_fmu(mechanism(name), version))
            built[name, version] = path
        return built[name, version]

    return get


def _state_names(mech):
    s = len(mech.model.drivers)
    coords = [str(c) for c in mech.chain.coords]
    return coords, coords + [f"d{c}" for c in coords[:s]]


def _reference_state(mech, t_end, params=None):
    tr = simulate(mech, t_end, method="dop853", rtol=1e-12, progress=False, params=params)
    assert tr.status == 0 and not tr.switches, tr.message
    s = len(mech.model.drivers)
    return tr, np.concatenate([tr.coords[-1], tr.rates[-1, :s]])


def _run_me(path, names, t_end, start_values=None, **kw):
    return fmpy.simulate_fmu(str(path), fmi_type="ModelExchange", solver="CVode", relative_tolerance=CVODE_RTOL,
                             stop_time=t_end, output_interval=1e-4, output=names, start_values=start_values or {},
                             **kw)


def _final(res, names):
    return np.array([res[n][-1] for n in names])


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", EXAMPLES)
def test_validates(fmus, name, version):
    assert validate_fmu(str(fmus(name, version))) == []
    if version == 3:  # and the build description against FMPy's copy of its schema
        import zipfile

        from lxml import etree

        xsd = Path(fmpy.__file__).parent / "schema" / "fmi3" / "fmi3BuildDescription.xsd"
        schema = etree.XMLSchema(etree.parse(str(xsd)))
        with zipfile.ZipFile(fmus(name, version)) as zf:
            assert schema.validate(etree.fromstring(zf.read("sources/buildDescription.xml"))), schema.error_log


@pytest.mark.parametrize("version", VERSIONS)
def test_exports_only_fmi_symbols(fmus, tmp_path, version):
    import zipfile

    from reducedmech.fmu.build import PLATFORM_DIR

    with zipfile.ZipFile(fmus("fourbar", version)) as zf:
        so = tmp_path / "fourbar.so"
        so.write_bytes(zf.read(f"binaries/{PLATFORM_DIR[version]}/fourbar.so"))
        assert "sources/LICENSE-FMI.txt" in zf.namelist()
    out = subprocess.run(["nm", "-D", "--defined-only", str(so)], capture_output=True, text=True, check=True).stdout
    symbols = [line.split()[-1] for line in out.splitlines() if line.strip()]
    assert symbols and all(s.startswith(f"fmi{version}") for s in symbols), symbols


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", FREE_RUNNING)
def test_model_exchange_matches_simulate(fmus, name, version):
    mech = mechanism(name)
    _, names = _state_names(mech)
    _, ref = _reference_state(mech, T_RUN)
    res = _run_me(fmus(name, version), names, T_RUN)
    assert res["time"][-1] == pytest.approx(T_RUN, abs=1e-12)
    assert np.max(np.abs(_final(res, names) - ref)) < STATE_TOL


def _constant_input(values):
    """An FMPy input signal: every ``tau.<driver>`` in ``values`` held constant."""
    dtype = [("time", np.float64)] + [(n, np.float64) for n in values]
    return np.array([(0.0, *values.values()), (1.0, *values.values())], dtype=dtype)


@pytest.mark.parametrize("version", VERSIONS)
def test_input_moment_is_a_load(fmus, version):
    """The four-bar's crank moment M1 lowered by D and the input tau.crank = D: the state
    of the plain spec. Without the input (M1 lowered alone) the run differs."""
    mech = mechanism("fourbar")
    _, names = _state_names(mech)
    _, ref = _reference_state(mech, T_RUN)
    D = 2.5
    lowered = {"M1": 6.0 - D}
    outputs = ["out.phi_crank", "out.dphi_crank"]
    res = _run_me(fmus("fourbar", version), names + ["input_power"] + outputs, T_RUN, start_values=lowered,
                  input=_constant_input({"tau.crank": D}))
    got = _final(res, names)
    assert np.max(np.abs(got - ref)) < STATE_TOL
    assert list(_final(res, outputs)) == [got[0], got[-1]]  # the driver's state, as outputs for a motor
    assert res["input_power"][-1] == pytest.approx(D * res["dphi_crank"][-1], rel=1e-14)
    plain = _run_me(fmus("fourbar", version), names, T_RUN, start_values=lowered)
    assert np.max(np.abs(_final(plain, names) - ref)) > 1e-3


@pytest.mark.parametrize("name, shifted, inputs", [
    ("slider_2dof", {"M1": 1.8, "Fs": 75.0}, {"tau.crank": 1.2, "tau.slide": 15.0}),
    ("paper_fivebar", {"M1": 160.0, "M4": 325.0}, {"tau.crank": 40.0, "tau.rocker": -25.0}),
])
def test_input_accelerations_are_exact(fmus, name, shifted, inputs):
    """At the start state, the loads shifted and the inputs making up for it: the
    accelerations of the plain spec to rounding (M^-1 tau of the coupled drivers); the
    shift alone changes them."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Model

    path = fmus(name, 2)
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    probe = [vr[v.name] for v in md.modelVariables if v.name.startswith("der(d")]

    def accelerations(values):
        fmu = FMU2Model(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier=name, instanceName="i")
        fmu.instantiate()
        try:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.setReal([vr[k] for k in values], list(values.values()))
            fmu.exitInitializationMode()
            return np.array(fmu.getReal(probe))
        finally:
            fmu.terminate()
            fmu.freeInstance()

    plain = accelerations({})
    assert len(plain) == 2
    assert np.max(np.abs(accelerations({**shifted, **inputs}) - plain) / np.abs(plain)) < 1e-14
    assert np.max(np.abs(accelerations(shifted) - plain) / np.abs(plain)) > 1e-3


@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name, loads, inputs, t_end", [
    # The crank's moment M1 and the slider's force -Fs (towards -x, against s): the
    # inputs' signs are the coordinates' (tau.slide = D pushes towards +x).
    ("slider_2dof", {"M1": (3.0, -1.2)}, {"tau.crank": 1.2}, T_RUN),
    ("paper_fivebar", {"M1": (200.0, -40.0), "M4": (300.0, 25.0)}, {"tau.crank": 40.0, "tau.rocker": -25.0}, 0.008),
])
def test_inputs_on_two_drivers(fmus, name, loads, inputs, t_end, version):
    """A 2-DOF mechanism with a constant input on each driver, the spec's loads shifted
    by the opposite amounts: the state of the plain spec (the coupled M^-1 tau of both
    drivers). The paper five-bar's run ends before its dead centre (t = 0.0104 s)."""
    mech = mechanism(name)
    _, names = _state_names(mech)
    start = {k: v0 + dv for k, (v0, dv) in loads.items()}
    if name == "slider_2dof":  # the slider's force: -(Fs + D) along x with tau.slide = D
        start["Fs"] = 60.0 + 15.0
        inputs = {**inputs, "tau.slide": 15.0}
    _, ref = _reference_state(mech, t_end)
    res = _run_me(fmus(name, version), names, t_end, start_values=start, input=_constant_input(inputs))
    assert res["time"][-1] == pytest.approx(t_end, abs=1e-12)
    assert np.max(np.abs(_final(res, names) - ref)) < STATE_TOL
    _, shifted = _reference_state(mech, t_end, params=start)
    assert np.max(np.abs(shifted - ref)) > 1e-4  # the inputs matter


def _run_me_driven(path, version, names, t_end, inputs):
    """Model Exchange under scipy's DOP853 (rtol = atol = 1e-12), the inputs set at every
    derivative evaluation to ``inputs(t)`` (name -> value): FMPy's CVode driver sets
    them only at its root-function calls, so its derivatives see a lagging time-varying
    input. Returns the final values of ``names``."""
    from ctypes import POINTER, c_double

    from fmpy import extract, read_model_description
    from scipy.integrate import DOP853

    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    n_states = len(md.derivatives)
    if version == 2:
        from fmpy.fmi2 import FMU2Model as Model
    else:
        from fmpy.fmi3 import FMU3Model as Model
    token = md.guid if version == 2 else md.instantiationToken
    fmu = Model(guid=token, unzipDirectory=extract(str(path)), modelIdentifier=md.modelExchange.modelIdentifier,
                instanceName="driven")
    get, put = (fmu.getReal, fmu.setReal) if version == 2 else (fmu.getFloat64, fmu.setFloat64)
    x = np.zeros(n_states)
    dx = np.zeros(n_states)
    px, pdx = x.ctypes.data_as(POINTER(c_double)), dx.ctypes.data_as(POINTER(c_double))

    def set_inputs(t):
        values = inputs(t)
        put([vr[n] for n in values], list(values.values()))

    def rhs(t, y):
        fmu.setTime(t)
        set_inputs(t)
        x[:] = y
        fmu.setContinuousStates(px, n_states)
        if version == 2:
            fmu.getDerivatives(pdx, n_states)
        else:
            fmu.getContinuousStateDerivatives(pdx, n_states)
        return dx.copy()

    fmu.instantiate()
    try:
        if version == 2:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
        else:
            fmu.enterInitializationMode(startTime=0.0)
        set_inputs(0.0)
        fmu.exitInitializationMode()
        if version == 2:
            fmu.newDiscreteStates()
        else:
            fmu.updateDiscreteStates()
        fmu.enterContinuousTimeMode()
        fmu.getContinuousStates(px, n_states)
        solver = DOP853(rhs, 0.0, x.copy(), t_end, rtol=1e-12, atol=1e-12)
        while solver.status == "running":
            solver.step()
            rhs(solver.t, solver.y)
            fmu.completedIntegratorStep()
        assert solver.status == "finished" and solver.t == t_end
        rhs(solver.t, solver.y)
        return np.array(get([vr[n] for n in names]))
    finally:
        fmu.terminate()
        fmu.freeInstance()


@pytest.mark.parametrize("version", VERSIONS)
def test_time_varying_input(fmus, tmp_path, version):
    """A ramp tau.crank = R t, set at every derivative evaluation, equals the four-bar
    whose crank moment is M1 + R t in the spec (a load that depends on t)."""
    import reducedmech
    from reducedmech.spec import bundled_spec

    R = 120.0
    text = Path(str(bundled_spec("fourbar"))).read_text(encoding="utf-8")
    spec = tmp_path / "fourbar_ramp.toml"
    spec.write_text(text.replace('moment = "M1"', f'moment = "M1 + {R!r}*t"'), encoding="utf-8")
    ramp = reducedmech.load(spec)
    _, names = _state_names(ramp)
    _, ref = _reference_state(ramp, T_RUN)
    _, plain = _reference_state(mechanism("fourbar"), T_RUN)
    got = _run_me_driven(fmus("fourbar", version), version, names, T_RUN, lambda t: {"tau.crank": R * t})
    assert np.max(np.abs(got - ref)) < 1e-7
    assert np.max(np.abs(plain - ref)) > 1e-3


@pytest.mark.parametrize("version", VERSIONS)
def test_co_simulation_holds_the_inputs(fmus, version):
    """Co-Simulation holds an input over the communication step: with tau.crank = D and
    M1 lowered by D it is the rk4 of the plain spec, as without inputs."""
    mech = mechanism("fourbar")
    _, names = _state_names(mech)
    tr = simulate(mech, T_RUN, method="rk4", dt=1e-4, progress=False)
    ref = np.concatenate([tr.coords[-1], tr.rates[-1, :1]])
    res = fmpy.simulate_fmu(str(fmus("fourbar", version)), fmi_type="CoSimulation", stop_time=T_RUN,
                            output_interval=1e-3, output=names, start_values={"M1": 4.0},
                            input=_constant_input({"tau.crank": 2.0}))
    assert np.max(np.abs(_final(res, names) - ref)) < 1e-10


@pytest.mark.parametrize("version", VERSIONS)
def test_inputs_keep_the_dead_centre_stop(fmus, version):
    """The paper five-bar with inputs on both drivers still stops at its dead-centre
    event (the solve with the ill-conditioned M is never reached), without solver error."""
    logs = []
    inputs = _constant_input({"tau.crank": 40.0, "tau.rocker": -25.0})
    res = _run_me(fmus("paper_fivebar", version), ["phi_crank", "dead_centre_margin"], 0.05, debug_logging=True,
                  logger=lambda *args: logs.append(args), input=inputs)
    t_stop = res["time"][-1]
    assert 0.009 < t_stop < 0.0111
    assert abs(res["dead_centre_margin"][-1]) < 1e-9
    assert [a[-2] for a in logs] == [b"logEvents"]


def test_energy_balance_with_inputs(fmus):
    """slider_2dof with inputs on both drivers (a moment and a force): d(T + V)/dt (central
    differences at 1e-5 s) is power + input_power, not power alone; the inputs' power is
    tau times the coordinates' rates, so their sign is the coordinates'."""
    h = 1e-5
    res = fmpy.simulate_fmu(str(fmus("slider_2dof", 2)), fmi_type="ModelExchange", solver="CVode",
                            relative_tolerance=CVODE_RTOL, stop_time=0.02, output_interval=h,
                            output=["T", "V", "power", "input_power"],
                            input=_constant_input({"tau.crank": 1.2, "tau.slide": 15.0}))
    energy = res["T"] + res["V"]
    rate = (energy[2:] - energy[:-2]) / (2 * h)
    total = (res["power"] + res["input_power"])[1:-1]
    scale = np.max(np.abs(total))
    assert np.max(np.abs(rate - total)) < 1e-6 * scale
    assert np.max(np.abs(rate - res["power"][1:-1])) > 0.05 * scale


def test_inputs_in_the_model_description(fmus):
    """One input per driver, in the drivers' order, start 0, with its unit; the drivers'
    coordinates and rates as outputs (the states are local: an importer connects these)."""
    for version in VERSIONS:
        md = fmpy.read_model_description(str(fmus("slider_2dof", version)))
        inputs = [v for v in md.modelVariables if v.causality == "input"]
        assert [v.name for v in inputs] == ["tau.crank", "tau.slide"]
        assert all(v.variability == "continuous" and float(v.start) == 0.0 for v in inputs)
        assert "[N m]" in inputs[0].description and "[N]" in inputs[1].description
        outputs = [v.name for v in md.modelVariables if v.causality == "output" and v.name.startswith("out.")]
        assert outputs == ["out.phi_crank", "out.s_slide", "out.dphi_crank", "out.ds_slide"]


def test_trial_states_do_not_move_the_branch(fmus):
    """A trial state far from the last accepted pose (the crank 2.8 rad on) is solved on
    the run's branch (tracked from that pose), and evaluating it leaves the warm start
    where it was: back at the start state, the derivatives are the start's, bit for bit."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Model

    mech = mechanism("fourbar")
    path = fmus("fourbar", 2)
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    states = [vr[n] for n in ("phi_crank", "dphi_crank")]
    probe = [vr[n] for n in ("der(phi_crank)", "der(dphi_crank)", "phi_rocker", "phi_coupler")]
    fmu = FMU2Model(guid=md.guid, unzipDirectory=extract(str(path)), modelIdentifier="fourbar", instanceName="i")
    fmu.instantiate()
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.newDiscreteStates()
        fmu.enterContinuousTimeMode()
        start = fmu.getReal(states)
        at_start = fmu.getReal(probe)
        tr = simulate(mech, T_RUN, method="dop853", rtol=1e-12, progress=False)
        assert tr.coords[-1, 0] - tr.coords[0, 0] > 2.5
        fmu.setTime(T_RUN)
        fmu.setReal(states, [tr.coords[-1, 0], tr.rates[-1, 0]])
        far = fmu.getReal(probe)
        assert far[1] == pytest.approx(tr.accs[-1, 0], rel=1e-9)
        assert far[2:] == pytest.approx(list(tr.coords[-1, 1:]), abs=1e-10)
        fmu.setTime(0.0)
        fmu.setReal(states, start)
        assert fmu.getReal(probe) == at_start
    finally:
        fmu.terminate()
        fmu.freeInstance()


@pytest.mark.parametrize("version", VERSIONS)
def test_co_simulation_is_the_rk4_of_simulate(fmus, version):
    """Co-Simulation's RK4 (steps of cs_max_step = 1e-4 s) is reducedmech's rk4 at that step."""
    mech = mechanism("fourbar")
    _, names = _state_names(mech)
    tr = simulate(mech, T_RUN, method="rk4", dt=1e-4, progress=False)
    ref = np.concatenate([tr.coords[-1], tr.rates[-1, :1]])
    res = fmpy.simulate_fmu(str(fmus("fourbar", version)), fmi_type="CoSimulation", stop_time=T_RUN,
                            output_interval=1e-3, output=names)
    assert np.max(np.abs(_final(res, names) - ref)) < 1e-10


@pytest.mark.parametrize("version", VERSIONS)
def test_parameter_override(fmus, version):
    """A tunable mass and a fixed length set through FMPy, as --set does in reducedmech."""
    mech = mechanism("fourbar")
    _, names = _state_names(mech)
    override = {"m2": 1.3, "a": 0.055}
    _, ref = _reference_state(mech, T_RUN, params=override)
    _, base = _reference_state(mech, T_RUN)
    res = _run_me(fmus("fourbar", version), names, T_RUN, start_values=override)
    got = _final(res, names)
    assert np.max(np.abs(got - ref)) < STATE_TOL
    assert np.max(np.abs(got - base)) > 1e-3  # the override matters


@pytest.mark.parametrize("version", VERSIONS)
def test_fivebar_stops_at_its_dead_centre(fmus, version):
    """The paper five-bar's default motion reaches a dead centre near t = 0.0104 s
    (reducedmech simulate at rtol 1e-12 switches charts at 0.011146 s): the FMU's event indicator stops
    the run there, without a solver error, at the state reducedmech reaches by then."""
    mech = mechanism("paper_fivebar")
    coords, names = _state_names(mech)
    logs = []
    res = _run_me(fmus("paper_fivebar", version), names + ["dead_centre_margin"], 0.05, debug_logging=True,
                  logger=lambda *args: logs.append(args))
    t_stop = res["time"][-1]
    assert [a[-2:] for a in logs] == [(b"logEvents", f"a dead centre at t = {float(t_stop)!r} s (singularity indicator "
                                                     f"{DEAD_CENTRE_TOL:g}): the run stops".encode())]
    assert 0.009 < t_stop < 0.0111
    assert abs(res["dead_centre_margin"][-1]) < 1e-9
    tr, ref = _reference_state(mech, t_stop)
    assert np.max(np.abs(_final(res, names) - ref)) < STATE_TOL
    from reducedmech.codegen.inmemory import numpy_module

    sing = numpy_module(mech).pose_check(tr.coords[-1], np.array(tr.params))[1]
    assert np.sqrt(np.min(sing)) == pytest.approx(DEAD_CENTRE_TOL, abs=1e-8)
    # Co-Simulation stops at the end of the first internal RK4 step (1e-4 s) past it.
    cs = fmpy.simulate_fmu(str(fmus("paper_fivebar", version)), fmi_type="CoSimulation", stop_time=0.05,
                           output_interval=1e-3, output=names + ["dead_centre_margin"],
                           **({"early_return_allowed": True} if version == 3 else {}))
    assert cs["time"][-1] == pytest.approx(0.0104, abs=1e-12)
    assert -0.05 < cs["dead_centre_margin"][-1] <= 0.0 < cs["dead_centre_margin"][-2]


@pytest.mark.parametrize("version", VERSIONS)
def test_a_failed_status_is_an_error_with_its_message(fmus, version):
    """A start the loops cannot close: the generated function's status in the log
    (fmiDiscard), exitInitializationMode fails (fmiError) with the reason."""
    from fmpy.fmi1 import FMICallException

    logs = []
    with pytest.raises(FMICallException, match="ExitInitializationMode failed"):
        _run_me(fmus("fourbar", version), ["phi_crank"], 0.01, start_values={"a": 0.5},
                logger=lambda *args: logs.append(args))
    discard, error = (2, 3)
    assert [(a[-3], a[-2]) for a in logs] == [(discard, b"logStatusDiscard"), (error, b"logStatusError")]
    assert logs[0][-1] == b"fourbar_solve_position: status 3 (ASSEMBLY_FAILED: the loops cannot close) at t = 0 s"
    assert logs[1][-1] == b"the start state does not assemble or has no accelerations"


def test_time_dependent_loads(fmus):
    """fourbar_motor's loads depend on t (test_model_exchange_matches_simulate runs it):
    its generated functions take the FMU's time."""
    from fmpy import extract

    wrapper = (Path(extract(str(fmus("fourbar_motor", 3)))) / "sources" / "fmi3_fourbar_motor.c").read_text()
    assert "fourbar_motor_accelerations(m->x, qd, p, m->r[VR_TIME], m->acc, m->eps)" in wrapper


@pytest.mark.parametrize("version", VERSIONS)
def test_deterministic(version):
    """Two builds of one spec (its own mechanism object each): byte-identical archives."""
    import reducedmech

    one = build_fmu(reducedmech.load(spec_path("slider_crank")), version)
    two = build_fmu(reducedmech.load(spec_path("slider_crank")), version)
    assert one == two


def test_spec_names_win_over_the_fmus_own(tmp_path):
    """A parameter called like an FMU variable (power, T) keeps its name; the FMU's own
    variable gets a _ appended, and the FMU is still valid."""
    import reducedmech
    from reducedmech.spec import bundled_spec

    text = Path(str(bundled_spec("fourbar"))).read_text(encoding="utf-8")
    spec = tmp_path / "fourbar.toml"
    spec.write_text(text.replace("M1 = 6.0", "power = 6.0").replace('moment = "M1"', 'moment = "power"')
                    .replace("m1 = 0.35", "T = 0.35").replace('m = "m1"', 'm = "T"'), encoding="utf-8")
    path = tmp_path / "fourbar.fmu"
    path.write_bytes(build_fmu(reducedmech.load(spec), 2))
    assert validate_fmu(str(path)) == []
    md = fmpy.read_model_description(str(path))
    by_name = {v.name: v for v in md.modelVariables}
    assert by_name["power"].causality == by_name["T"].causality == "parameter"
    assert by_name["power_"].causality == by_name["T_"].causality == "output"


def test_deterministic_across_processes(tmp_path):
    """`reducedmech generate --target fmu` in two processes with empty caches of their
    own (derived and rendered afresh): byte-identical files."""
    import os
    import sys

    out = []
    for k in range(2):
        env = {**os.environ, "REDUCEDMECH_CACHE": str(tmp_path / f"cache{k}")}
        folder = tmp_path / f"out{k}"
        res = subprocess.run([sys.executable, "-m", "reducedmech.cli", "generate", "slider_crank", "--target", "fmu",
                              "--out", str(folder)], capture_output=True, text=True, env=env, timeout=600)
        assert res.returncode == 0, res.stderr
        out.append({p.name: p.read_bytes() for p in folder.iterdir()})
    assert sorted(out[0]) == ["slider_crank_fmi2.fmu", "slider_crank_fmi3.fmu"]
    assert out[0] == out[1]


def test_xml_escapes_text():
    text = 'a <b> & "c" \x01 end'
    lay = Layout((Variable("time", 0, "independent", "continuous", None),
                  Variable('p<&">', 1, "parameter", "fixed", "exact", 0.5, description=text)),
                 1, 0, 0, 1, False, {})
    desc = Description(model_name="m", identifier="m", description=text, tool="t", token="{x}", sources=("m.c",),
                       stop_time=1.0, tolerance=1e-10)
    for version in VERSIONS:
        xml = model_description(lay, desc, version)
        assert xml == model_description(lay, desc, version)
        root = ET.fromstring(xml.encode())
        assert root.get("description") == text.replace("\x01", "\ufffd")
        names = [e.get("name") for e in root.iter() if e.tag in ("ScalarVariable", "Float64")]
        assert names == ["time", 'p<&">']


def test_cli_writes_one_fmu(tmp_path, capsys):
    from reducedmech.cli import main

    out = tmp_path / "out"
    assert main(["generate", "slider_crank", "--target", "fmu", "--fmi", "2", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["slider_crank.fmu"]
    assert validate_fmu(str(out / "slider_crank.fmu")) == []
    assert capsys.readouterr().out.strip() == str(out / "slider_crank.fmu")


def test_cli_without_compiler(tmp_path, capsys, monkeypatch):
    from reducedmech.cli import main

    monkeypatch.setenv("CC", "no-such-compiler-reducedmech")
    out = tmp_path / "out"
    assert main(["generate", "fourbar", "--target", "fmu", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "no C compiler" in err and "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize("argv", [["--check"], ["--fold"]])
def test_cli_refuses_options_of_the_sources(tmp_path, capsys, argv):
    from reducedmech.cli import main

    assert main(["generate", "fourbar", "--target", "fmu", "--out", str(tmp_path / "o"), *argv]) == 2
    err = capsys.readouterr().err
    assert argv[0] in err and len(err.strip().splitlines()) == 1


def test_cli_fmi_needs_the_fmu_target(tmp_path, capsys):
    from reducedmech.cli import main

    assert main(["generate", "fourbar", "--target", "c", "--fmi", "3", "--out", str(tmp_path / "o")]) == 2
    assert "--fmi" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.parametrize("version", VERSIONS)
@pytest.mark.parametrize("name", ["fourbar", "paper_fivebar", "slider_2dof", "pendulum"])
def test_wrapper_under_the_sanitizers(tmp_path, name, version):
    """The wrapper and the module under AddressSanitizer and UndefinedBehaviorSanitizer,
    driven through the FMI calls by tests/c/fmu_harness.c (Model Exchange to the end or
    the dead centre, every getter, refused calls, reset, Co-Simulation), with inputs set
    on the drivers (the inputs' solve M^-1 tau runs at every evaluation)."""
    from reducedmech.fmu import fmu_files
    from reducedmech.fmu.wrapper import wrapper_name

    files = fmu_files(mechanism(name), version)
    for path, data in files.items():
        if path.startswith("sources/"):
            (tmp_path / path[len("sources/"):]).write_bytes(data)
    root = ET.fromstring(files["modelDescription.xml"])
    token = root.get("guid" if version == 2 else "instantiationToken")
    tags = ("ScalarVariable",) if version == 2 else ("Float64",)
    variables = [e for e in root.iter() if e.tag in tags]
    nx = sum(1 for e in root.iter() if e.tag in ("Real", "Float64") and e.get("derivative") is not None)
    nz = 1 if any(e.get("name") == "dead_centre_margin" for e in variables) else 0
    fixed = next(e.get("valueReference") for e in variables
                 if e.get("causality") == "parameter" and e.get("variability") == "fixed")
    harness = Path(__file__).parent / "c" / "fmu_harness.c"
    exe = tmp_path / "harness"
    # No -Werror here: the FMU's own build has it (at -O2); at -O1 with the sanitizers gcc
    # may warn falsely of maybe-uninitialized work arrays in the generated module's RK4.
    cmd = ["gcc", "-std=c99", "-O1", "-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-Wall",
           "-Wextra", "-pedantic", f"-DFMI_VERSION={version}", "-I", str(tmp_path), str(harness),
           str(tmp_path / wrapper_name(mechanism(name).model.name, version)),
           str(tmp_path / f"{mechanism(name).model.name}.c"), "-o", str(exe), "-lm"]
    build = subprocess.run(cmd, capture_output=True, text=True)
    if build.returncode != 0 and "sanitize" in build.stderr:
        pytest.skip("the compiler has no AddressSanitizer / UndefinedBehaviorSanitizer")
    assert build.returncode == 0, build.stderr
    env = {"ASAN_OPTIONS": "detect_leaks=0:halt_on_error=1", "UBSAN_OPTIONS": "print_stacktrace=1:halt_on_error=1",
           "PATH": "/usr/bin:/bin"}
    inputs = [e.get("valueReference") for e in variables if e.get("causality") == "input"]
    assert len(inputs) == len(mechanism(name).model.drivers)
    res = subprocess.run([str(exe), token, str(len(variables)), str(nx), str(nz), fixed, *inputs],
                         capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 0 and res.stdout.strip() == "ok", res.stderr[-3000:]
