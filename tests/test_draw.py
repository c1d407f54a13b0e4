"""``reducedmech draw``: every bundled and test spec drawn at its instant without a
derivation, through the one drawing routine that poses.png and the GIF use too."""

import numpy as np
import pytest

import reducedmech
from reducedmech import plots
from reducedmech.cli import main
from reducedmech.drawing import Scene

from conftest import BUNDLED, SPECS, spec_path

ALL = BUNDLED + sorted(p.stem for p in SPECS.glob("*.toml"))


@pytest.mark.parametrize("name", ALL)
def test_every_spec_is_drawn_before_any_derivation(name, tmp_path):
    mech = reducedmech.load(spec_path(name))
    st = mech.assemble()
    fig = plots.draw_instant(mech, st)
    assert "_equations" not in mech.__dict__  # drawn from the spec and the position analysis alone
    ax = fig.axes[0]
    labels = {t.get_text() for t in ax.texts}
    assert {j.name for j in mech.model.joints if j.kind == "revolute"} <= labels
    assert set(mech.model.bodies) <= labels
    # The scene's poses are the mechanism's own
    scene = Scene(mech, st.params)
    for b, (origin, theta) in scene.poses(st.coords).items():
        want = mech.body_poses(st)[b]
        assert np.allclose([*origin, theta], want, rtol=0, atol=1e-12)


def test_cli_draw(tmp_path, capsys):
    out = tmp_path / "fb.png"
    assert main(["draw", "fourbar", "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "wrote" in capsys.readouterr().out
    assert main(["draw", "fourbar", "--out", str(tmp_path)]) == 2  # a folder
    assert "cannot write the output" in capsys.readouterr().err
    assert main(["draw", "fourbar", "--set", "a=0.5", "--out", str(tmp_path / "x.png")]) == 2  # cannot assemble
    assert not (tmp_path / "x.png").exists()
