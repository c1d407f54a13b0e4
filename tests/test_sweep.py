"""Design sweeps (reducedmech sweep, reducedmech.grid): a four-bar over 3 parameters x 20
values x 360 crank angles (8000 designs); in this process and on a LocalCluster of 2
workers, the same bytes; killed halfway and rerun, it resumes and gives the same table;
its best design and its summaries agree with a brute-force evaluation written here
(two circles for the pose, finite differences of the energies for the torque), not
with reducedmech's code; bad inputs are one line and exit code 2, nothing written."""

import csv
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from reducedmech.cli import main
from reducedmech.grid import parse_axis
from reducedmech.grid.axes import build_grid

from conftest import mechanism

#: Its module fixtures are built once, on one worker (pytest-xdist, --dist loadgroup).
pytestmark = pytest.mark.xdist_group("sweep")


def _parquet():
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return False
    return True


def _dask():
    try:
        import dask  # noqa: F401
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


GRID = ["--param", "a=0.04:0.12:20", "--param", "c=0.10:0.17:20", "--param", "m3=0.3:1.2:20"]
ARGS = ["sweep", "fourbar", *GRID, "--points", "360", "--delta", "0.02", "--chunk", "100", "--no-progress",
        *(["--format", "parquet"] if _parquet() else [])]


def _table(path):
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {k: np.array([r[k] for r in rows]) for k in rows[0]}


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "local"
    assert main([*ARGS, "--out", str(out)]) == 0
    return out


def test_axes_and_grid_order():
    assert parse_axis("a=0.04:0.07:4") == ("a", (0.04, 0.05, 0.06, 0.07))
    assert parse_axis("m3=2,4,8") == ("m3", (2.0, 4.0, 8.0))
    grid = build_grid(mechanism("fourbar"), ["a=0.04:0.07:4", "m3=2,4,8"])
    assert grid.size == 12 and grid.shape == (4, 3)
    v = grid.values(0, 12)
    assert list(v["m3"][:4]) == [2.0, 4.0, 8.0, 2.0] and list(v["a"][:4]) == [0.04, 0.04, 0.04, 0.05]
    P = grid.params(3, 5)
    assert P.shape == (2, 16) and list(P[:, 0]) == [0.05, 0.05] and list(P[:, 10]) == [2.0, 4.0]


def test_a_sweep_of_8000_designs_writes_one_row_each(local, capsys):
    t = _table(local / "sweep.csv")
    assert len(t["a"]) == 8000
    assert set(t["status"]) == {"ok", "no_full_turn", "singular"}
    assert len(list((local / "chunks").glob("chunk-*.npz"))) == 80
    # A design that cannot turn fully: dead centres bound its range, no flywheel.
    partial = t["status"] == "no_full_turn"
    assert np.all(t["dead_centres"][partial].astype(float) == 1) and np.all(t["J_fly"][partial] == "nan")
    assert np.all(t["feasible_fraction"][partial].astype(float) < 1)
    # Its feasible range is one arc of the crank's turn (1 deg per pose), the full turn otherwise.
    lo, hi = t["feasible_from"].astype(float), t["feasible_to"].astype(float)
    assert np.allclose(hi[partial] - lo[partial], t["feasible_fraction"][partial].astype(float) * 360 - 1)
    assert np.allclose(hi[~partial] - lo[~partial], 360)


@pytest.mark.skipif(not _parquet(), reason="pyarrow is not installed (pip install 'reducedmech[sweep]')")
def test_the_parquet_table_holds_the_csv_table(local):
    import pyarrow.parquet as pq

    table = pq.read_table(local / "sweep.parquet")
    t = _table(local / "sweep.csv")
    assert table.column_names == list(t)
    assert table.column("status").to_pylist() == list(t["status"])
    for name in ("a", "tau_rms", "J_fly"):
        assert np.array_equal(table.column(name).to_numpy(), t[name].astype(float), equal_nan=True)


def test_best_rows_and_a_heat_map(tmp_path, capsys):
    pytest.importorskip("matplotlib")
    out = tmp_path / "plot"
    args = ["sweep", "fourbar", "--param", "a=0.04:0.12:6", "--param", "c=0.10:0.17:5", "--param", "m3=0.3,0.9",
            "--best", "transmission_min", "--top", "2", "--plot", "transmission_min", "--no-progress"]
    assert main([*args, "--out", str(out)]) == 0
    report = capsys.readouterr().out
    rows = report.split("best by transmission_min (status ok):")[1].strip().splitlines()[1:3]
    best = [float(r.split()[-1]) for r in rows]
    t = _table(out / "sweep.csv")
    ok = t["status"] == "ok"
    assert best[0] == pytest.approx(t["transmission_min"][ok].astype(float).max(), rel=1e-8) and best[0] >= best[1]
    png = (out / "transmission_min.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def _four_bar_positions(phi, a, b, c, d, px, py, branch):
    """Two circles: B on the crank, C where the coupler (from B) meets the rocker (from D)."""
    Bx, By = a * np.cos(phi), a * np.sin(phi)
    dx, dy = d - Bx, -By
    dist = np.hypot(dx, dy)
    cos_alpha = (b * b + dist * dist - c * c) / (2 * b * dist)
    closes = np.abs(cos_alpha) <= 1
    alpha = np.arccos(np.clip(cos_alpha, -1, 1))
    th2 = np.arctan2(dy, dx) + branch * alpha
    Cx, Cy = Bx + b * np.cos(th2), By + b * np.sin(th2)
    th3 = np.arctan2(Cy, Cx - d)
    return Bx, By, th2, th3, closes


def _brute_force(P, phi0, branch, omega, n=360):
    """The torque for constant speed, J* and the full-turn flag of each design (rows of
    the fourbar's parameters) over n crank angles, independently: T and V from the poses,
    tau = (omega^2 / 2) dJ*/dphi + dV/dphi - M1 - F . dP/dphi (power balance, T =
    J* omega^2 / 2), derivatives by fourth-order central differences."""
    a, b, c, d, px, py, m1, J1A, m2, JC2, m3, JC3, M1, FPx, FPy = (P[:, k:k + 1] for k in range(15))
    g = 9.81
    phi = phi0 + 2 * np.pi * np.arange(n) / n

    def fd(f, x, h):
        return (f(x - 2 * h) - 8 * f(x - h) + 8 * f(x + h) - f(x + 2 * h)) / (12 * h)

    def points(x):
        Bx, By, th2, th3, _ = _four_bar_positions(x, a, b, c, d, px, py, branch)
        G2 = (Bx + 0.095 * np.cos(th2) - 0.025 * np.sin(th2), By + 0.095 * np.sin(th2) + 0.025 * np.cos(th2))
        G3 = (d + c / 2 * np.cos(th3), c / 2 * np.sin(th3))
        Pp = (Bx + px * np.cos(th2) - py * np.sin(th2), By + px * np.sin(th2) + py * np.cos(th2))
        G1 = (0.02 * np.cos(x), 0.02 * np.sin(x))
        return np.stack(np.broadcast_arrays(*G1, *G2, *G3, *Pp, th2, th3))

    def kinetic(x):  # T / omega^2 * 2 = J*(phi)
        dp = fd(points, x, 1e-4)
        return (J1A + m2 * (dp[2] ** 2 + dp[3] ** 2) + JC2 * dp[8] ** 2 + m3 * (dp[4] ** 2 + dp[5] ** 2)
                + JC3 * dp[9] ** 2)

    def potential(x):
        p = points(x)
        return g * (m1 * p[1] + m2 * p[3] + m3 * p[5])

    Jstar = kinetic(phi)
    dP = fd(points, phi, 1e-4)
    tau = 0.5 * omega ** 2 * fd(kinetic, phi, 1e-3) + fd(potential, phi, 1e-4) - M1 - (FPx * dP[6] + FPy * dP[7])
    Bx, By, th2, th3, closes = _four_bar_positions(phi, a, b, c, d, px, py, branch)
    # The transmission angle at C: between the coupler (C to B) and the rocker (C to D).
    mu = np.abs(np.angle(np.exp(1j * (th2 - th3))))
    quality = np.degrees(np.minimum(mu, np.pi - mu)).min(axis=1)
    return tau, Jstar, closes.all(axis=1), quality


def test_best_design_agrees_with_a_brute_force_evaluation(local, capsys):
    t = _table(local / "sweep.csv")
    mech = mechanism("fourbar")
    st = mech.assemble()
    P = np.tile(np.array(st.params), (8000, 1))
    for k, name in ((0, "a"), (2, "c"), (10, "m3")):
        P[:, k] = t[name].astype(float)
    phi0, th2_0, th3_0 = st.coords[0], st.coords[2], st.coords[1]
    # The branch of the spec's pose, by the two circles at the instant.
    branch = min((1, -1), key=lambda s: abs(_four_bar_positions(phi0, *st.params[:6], s)[2] - th2_0))
    assert abs(_four_bar_positions(phi0, *st.params[:6], branch)[3] - th3_0) < 1e-9
    # The kinematics depend on a and c only, tau and J* are linear in m3: evaluate the 400
    # linkages at m3 = 0 and 1 and combine.
    links, which = np.unique(P[:, [0, 2]], axis=0, return_inverse=True)
    L = np.tile(np.array(st.params), (2 * len(links), 1))
    L[:, [0, 2]] = np.tile(links, (2, 1))
    L[:, 10] = np.repeat([0.0, 1.0], len(links))
    tau_l, J_l, full_l, quality_l = _brute_force(L, phi0, branch, 12.0)
    n = len(links)
    m3 = P[:, 10:11]
    tau = tau_l[:n][which] + m3 * (tau_l[n:] - tau_l[:n])[which]
    Jstar = J_l[:n][which] + m3 * (J_l[n:] - J_l[:n])[which]
    full = full_l[:n][which]
    quality = quality_l[:n][which]
    rms = np.sqrt(np.mean(tau ** 2, axis=1))
    ok = t["status"] == "ok"
    # Feasibility: a full turn exactly where the two circles meet at every angle (designs on
    # the Grashof boundary a + b = c + d, where rounding decides, left out).
    edge = np.abs(P[:, 0] + P[:, 1] - P[:, 2] - P[:, 3]) < 1e-9
    turns = t["full_turn"].astype(float) == 1
    assert np.array_equal(turns[~edge], full[~edge])
    # Every regular design's summaries, and the best design by tau_rms.
    assert np.allclose(t["tau_rms"][ok].astype(float), rms[ok], rtol=1e-7, atol=0)
    assert np.allclose(t["Jstar_max"][ok].astype(float), Jstar[ok].max(axis=1), rtol=1e-7, atol=0)
    assert np.allclose(t["transmission_min"][ok].astype(float), quality[ok], rtol=0, atol=1e-9)
    best_brute = np.flatnonzero(ok)[np.argmin(rms[ok])]
    assert main([*ARGS, "--out", str(local), "--best", "tau_rms", "--top", "1"]) == 0
    out = capsys.readouterr().out
    assert "0 chunks computed, 80 reused" in out
    row = out.split("best by tau_rms (status ok):")[1].strip().splitlines()[1].split()
    assert [float(v) for v in row[:3]] == pytest.approx([P[best_brute, 0], P[best_brute, 2], P[best_brute, 10]],
                                                        rel=1e-7)


@pytest.mark.skipif(not _dask(), reason="dask.distributed is not installed (pip install 'reducedmech[sweep]')")
def test_a_local_cluster_of_two_workers_gives_the_same_bytes(local, tmp_path):
    out = tmp_path / "dask"
    assert main([*ARGS, "--workers", "2", "--out", str(out)]) == 0
    for name in ("sweep.csv", "sweep.parquet") if _parquet() else ("sweep.csv",):
        assert (out / name).read_bytes() == (local / name).read_bytes(), name


@pytest.mark.skipif(not _dask(), reason="dask.distributed is not installed (pip install 'reducedmech[sweep]')")
def test_a_running_scheduler_gives_the_same_table(tmp_path, capsys, monkeypatch):
    from dask.distributed import LocalCluster

    import reducedmech.grid.run

    small = ["sweep", "fourbar", "--param", "a=0.05:0.07:5", "--param", "m3=0.3,0.9", "--chunk", "3", "--no-progress"]
    assert main([*small, "--out", str(tmp_path / "here")]) == 0
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        assert main([*small, "--scheduler", cluster.scheduler_address, "--out", str(tmp_path / "there")]) == 0
    assert (tmp_path / "there" / "sweep.csv").read_bytes() == (tmp_path / "here" / "sweep.csv").read_bytes()
    capsys.readouterr()
    monkeypatch.setattr(reducedmech.grid.run, "CONNECT_TIMEOUT", "1s")
    assert main([*small, "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path / "nowhere")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--scheduler: cannot connect to the Dask scheduler" in err


def test_killed_halfway_it_resumes_and_gives_the_same_table(local, tmp_path, capsys):
    out = tmp_path / "killed"
    proc = subprocess.Popen([sys.executable, "-m", "reducedmech.cli", *ARGS, "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    chunks = out / "chunks"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        if chunks.is_dir() and len(list(chunks.glob("chunk-*.npz"))) >= 10:
            break
        time.sleep(0.01)
    if proc.poll() is not None:
        pytest.fail("the sweep finished before it could be killed")
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    done = len(list(chunks.glob("chunk-*.npz")))
    assert 10 <= done < 80
    # A chunk damaged on disk is computed again.
    victim = sorted(chunks.glob("chunk-*.npz"))[0]
    victim.write_bytes(victim.read_bytes()[:200])
    capsys.readouterr()
    assert main([*ARGS, "--out", str(out)]) == 0
    report = capsys.readouterr().out
    assert f"{80 - done + 1} chunks computed, {done - 1} reused" in report
    assert (out / "sweep.csv").read_bytes() == (local / "sweep.csv").read_bytes()


@pytest.mark.parametrize("args, where", [
    (["--param", "zz=1:2:3"], "--param zz: unknown parameter 'zz'"),
    (["--param", "a=0.1:0.05:3"], "--param a: the range 0.1:0.05 is empty"),
    (["--param", "a=0.04:0.07:x"], "--param a: the count 'x' is not a whole number"),
    (["--param", "a=0.04:0.07:0"], "--param a: the count 0 is out of range"),
    (["--param", "a"], "--param: expected NAME=START:STOP:COUNT"),
    (["--param", "m3=-1,2"], "mass must be positive"),
    (["--param", "a=0.04,nan"], "--param a: 'nan' is not a finite number"),
    (["--param", "a=0.05,0.06", "--best", "tau"], "--best: 'tau' is not a column"),
    (["--param", "a=0.05,0.06", "--plot", "tau_rms"], "--plot: a heat map needs two swept parameters"),
    (["--param", "a=0.05,0.06", "--points", "2"], "--points: 2 is out of range"),
    ([], "--param: no parameter to sweep"),
])
def test_bad_inputs_are_one_line_and_exit_2_and_write_nothing(args, where, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["sweep", "fourbar", *args, "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("reducedmech: error: ") and where in err, err
    assert not out.exists()


@pytest.mark.parametrize("spec", ["fourbar", "slider_crank", "slider_2dof", "paper_fivebar", "geared_fivebar",
                                  "fourbar_motor", "pendulum"])
def test_the_pose_function_gives_the_modules_route_to_rounding(spec):
    """The cycle kernel's generated pose function against the module's own three calls
    at every pose, over designs around the spec's (some beyond a dead centre); loads that
    depend on time (fourbar_motor) and a mechanism without loops (pendulum: no pose
    function) included."""
    from reducedmech.grid import make_setup
    from reducedmech.grid.kernel import SUMMARY, CycleKernel
    from reducedmech.grid.setup import is_angle

    mech = mechanism(spec)
    st = mech.assemble()
    params = [f"{p.name}={0.7 * v}:{1.3 * v}:5" for p, v in zip(mech.model.parameters, st.params) if v][:3]
    for q in (q for q in range(len(mech.model.drivers)) if is_angle(mech, q)):
        su = make_setup(mech, spec, params, points=90, driver=mech.model.drivers[q].name)
        qd = np.zeros(len(mech.model.drivers))
        qd[q] = su.omega
        P = su.grid.params(0, su.grid.size)
        args = (P, su.angles(), su.drivers0, qd, su.guess)
        tau, S, summ = CycleKernel(mech, q)(*args)
        tau0, S0, summ0 = CycleKernel(mech, q, fused=False)(*args)
        assert np.array_equal(S, S0)
        assert np.array_equal(np.isnan(summ), np.isnan(summ0))
        scale = np.max(np.abs(np.nan_to_num(summ0)), axis=0)
        for k, name in enumerate(SUMMARY):
            assert np.allclose(summ[:, k], summ0[:, k], rtol=1e-11, atol=1e-11 * scale[k], equal_nan=True), name
        assert np.allclose(tau, tau0, rtol=1e-11, atol=1e-11 * np.max(np.abs(np.nan_to_num(tau0))), equal_nan=True)


def test_the_progress_bar_is_drawn_on_a_terminal_only(monkeypatch):
    """tqdm's bar goes to a terminal; a pipe or a log file gets none of its lines."""
    import io

    pytest.importorskip("tqdm")
    from reducedmech.grid import run

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    monkeypatch.setattr(sys, "stderr", io.StringIO())
    assert run._progress(10, 0, True) is None
    monkeypatch.setattr(sys, "stderr", Terminal())
    bar = run._progress(10, 0, True)
    assert bar is not None
    bar.close()
    assert run._progress(10, 0, False) is None
