"""The tests run against the installed package; in CI (REDUCEDMECH_REQUIRE_INSTALLED=1)
that is a non-editable wheel install, which must still find its templates."""

import os
from importlib import resources
from pathlib import Path

import pytest

import reducedmech

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.skipif(os.environ.get("REDUCEDMECH_REQUIRE_INSTALLED") != "1", reason="set in CI (.ci/run) only")
def test_tests_use_the_installed_wheel():
    installed = Path(reducedmech.__file__).resolve().parent
    assert installed != ROOT / "reducedmech"
    assert "site-packages" in installed.parts


def test_templates_are_package_data():
    base = resources.files("reducedmech.templates")
    for name in ("numpy/MECHANISM.py.jinja", "c/MECHANISM.h.jinja", "c/MECHANISM.c.jinja"):
        assert base.joinpath(*name.split("/")).is_file()
