"""The content-hash cache (reducedmech.cache): where it lives, what its keys depend on,
that a warm entry replaces the work, that a corrupt entry is rebuilt and never used,
that several processes can share it, and ``reducedmech cache info|clear``."""

import json
import os
import pickle
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import reducedmech
from reducedmech import cache, derivations
from reducedmech.cli import main
from reducedmech.codegen.generate import generate_files
from reducedmech.spec import bundled_spec, load_spec

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture
def store(tmp_path, monkeypatch):
    """A fresh, empty cache folder for one test."""
    monkeypatch.setenv("REDUCEDMECH_CACHE", str(tmp_path / "cache"))
    monkeypatch.delenv("REDUCEDMECH_NO_CACHE", raising=False)
    return tmp_path / "cache"


def _spec_copy(tmp_path, name="paper_fivebar", as_name=None):
    folder = tmp_path / f"copy-{len(list(tmp_path.iterdir()))}"
    folder.mkdir()
    dst = folder / f"{as_name or name}.toml"
    shutil.copyfile(str(bundled_spec(name)), dst)
    return dst


def _entries(store, kind):
    return sorted((store / kind).glob("*.entry")) if (store / kind).is_dir() else []


def test_the_folder_is_the_override_or_the_platforms_user_cache(monkeypatch, tmp_path):
    monkeypatch.setenv("REDUCEDMECH_CACHE", str(tmp_path / "x"))
    assert cache.root() == tmp_path / "x"
    monkeypatch.delenv("REDUCEDMECH_CACHE")
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setattr(sys, "platform", "linux")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache.root() == tmp_path / "xdg" / "reducedmech"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert cache.root() == tmp_path / ".cache" / "reducedmech"
    monkeypatch.setattr(sys, "platform", "darwin")
    assert cache.root() == tmp_path / "Library" / "Caches" / "reducedmech"
    monkeypatch.setattr(sys, "platform", "win32")
    monkeypatch.setenv("LOCALAPPDATA", str(tmp_path / "local"))
    assert cache.root() == tmp_path / "local" / "reducedmech" / "Cache"


def test_keys_follow_the_content_the_set_values_the_version_and_the_target(tmp_path, monkeypatch):
    a = load_spec(_spec_copy(tmp_path))
    moved = load_spec(_spec_copy(tmp_path))  # the same content in another folder
    renamed = load_spec(_spec_copy(tmp_path, as_name="other_name"))
    changed = load_spec(_spec_copy(tmp_path), overrides={"L": 0.12})
    assert a.source != moved.source
    content = cache.model_content(a)
    assert cache.model_content(moved) == content
    assert cache.model_content(renamed) != content  # the generated header quotes the file's name
    assert cache.model_content(changed) != content
    k = cache.key("code", content, "numpy", False)
    assert cache.key("code", content, "numpy", False) == k
    assert cache.key("code", content, "c", False) != k
    assert cache.key("code", content, "numpy", True) != k
    assert cache.key("code", cache.model_content(changed), "numpy", False) != k
    # A value that prints alike but differs in the last bit is another spec.
    p = dict(a.defaults)
    nudged = load_spec(_spec_copy(tmp_path), overrides={"L": float(np.nextafter(p["L"], 1.0))})
    assert cache.model_content(nudged) != content
    # Another package version or other package code: other keys.
    monkeypatch.setattr(reducedmech, "__version__", "0.0.0-test")
    cache._versions.cache_clear()
    try:
        assert cache.key("code", content, "numpy", False) != k
    finally:
        monkeypatch.undo()
        cache._versions.cache_clear()
    assert cache.key("code", content, "numpy", False) == k
    monkeypatch.setattr(cache, "code_fingerprint", lambda: "0" * 64)
    assert cache.key("code", content, "numpy", False) != k


def _no_derivation(*args, **kw):
    raise AssertionError("derived again: the cache entry was not used")


def test_a_warm_derivation_is_the_same_derivation(store, tmp_path, monkeypatch):
    path = _spec_copy(tmp_path)
    fresh = reducedmech.load(path)
    want = fresh.derive().evaluate(fresh.instant())
    assert len(_entries(store, "derive")) == 1
    monkeypatch.setattr(derivations, "_derive", _no_derivation)
    other = reducedmech.load(_spec_copy(tmp_path))  # same content, another path
    got = other.derive().evaluate(other.instant())
    assert got.accelerations == want.accelerations and got.Jstar == want.Jstar and got.mu == want.mu
    assert other.derive().derived.model is other.model  # messages name this spec's path


def test_generated_code_comes_from_the_cache_byte_identical(store, monkeypatch):
    mech = reducedmech.load("paper_fivebar")
    files = generate_files(mech, "all")
    golden = REPO / "generated" / "paper_fivebar"
    assert {n: (golden / n).read_text(encoding="utf-8") for n in files} == files
    monkeypatch.setattr(derivations, "_derive", _no_derivation)
    again = reducedmech.load("paper_fivebar")
    assert generate_files(again, "all") == files
    assert "_equations" not in again.__dict__  # no derivation was needed at all


@pytest.mark.parametrize("damage", ["flip a byte", "truncate", "valid digest, not a pickle", "another model"])
def test_a_corrupt_derivation_is_rebuilt_never_used(store, tmp_path, damage):
    path = _spec_copy(tmp_path)
    want = reducedmech.load(path).derive().evaluate().accelerations
    (entry,) = _entries(store, "derive")
    data = entry.read_bytes()
    key = entry.name[:-len(".entry")]
    if damage == "flip a byte":
        entry.write_bytes(data[:-100] + bytes([data[-100] ^ 0x20]) + data[-99:])
    elif damage == "truncate":
        entry.write_bytes(data[:len(data) // 2])
    elif damage == "valid digest, not a pickle":
        cache.write("derive", key, b"not a pickle")
    else:
        fourbar = reducedmech.load("fourbar").derive().derived
        cache.write("derive", key, pickle.dumps(fourbar))
    calls = []
    original = derivations._derive

    def counting(*a, **kw):
        calls.append(1)
        return original(*a, **kw)

    derivations._derive, saved = counting, derivations._derive
    try:
        got = reducedmech.load(path).derive().evaluate().accelerations
    finally:
        derivations._derive = saved
    assert calls == [1]
    assert got == want
    assert entry in _entries(store, "derive")
    rebuilt = pickle.loads(cache.read("derive", key))  # whole again, and this model's
    assert cache.model_content(rebuilt.model) == cache.model_content(load_spec(path))


def test_a_corrupt_code_entry_is_regenerated(store):
    mech = reducedmech.load("fourbar")
    files = generate_files(mech, "numpy")
    (entry,) = _entries(store, "code")
    entry.write_bytes(entry.read_bytes().replace(b"def ", b"xyz ", 1))
    assert generate_files(reducedmech.load("fourbar"), "numpy") == files


def test_a_damaged_compiled_library_is_rebuilt(store, tmp_path):
    pytest.importorskip("cffi")
    from reducedmech.codegen.cload import compile_shared, load_c

    mech = reducedmech.load("fourbar")
    folder = tmp_path / "gen"
    reducedmech.codegen.generate(mech, folder, target="c")
    so = compile_shared(folder / "fourbar.c")
    good = so.read_bytes()
    so.write_bytes(good[: len(good) // 3])  # a crash in the middle of a copy, say
    assert not cache.sealed(so) and not so.exists()
    so2 = compile_shared(folder / "fourbar.c")
    assert so2 == so and cache.sealed(so)
    st = mech.assemble()
    acc, _, status = load_c(folder / "fourbar.c").accelerations(np.array(st.coords), np.array(st.rates))
    assert status == 0
    assert np.allclose(acc, [mech.derive().evaluate(st).accelerations[d.name] for d in mech.model.drivers],
                       rtol=1e-13, atol=0)


def test_off_means_nothing_is_written(store, monkeypatch):
    monkeypatch.setenv("REDUCEDMECH_NO_CACHE", "1")
    generate_files(reducedmech.load("slider_crank"), "numpy")
    assert not _entries(store, "derive") and not _entries(store, "code")


def test_processes_share_one_folder(store, tmp_path):
    """Three processes solve the same new spec at once into an empty cache: each gives
    the answer, one entry of each kind is left, and no temporary file."""
    path = _spec_copy(tmp_path)
    env = {**os.environ, "REDUCEDMECH_CACHE": str(store)}
    cmd = [sys.executable, "-m", "reducedmech.cli", "solve", str(path), "--json"]
    procs = [subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(3)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0, 0], [o[1] for o in outs]
    answers = [json.loads(o[0])["accelerations"] for o in outs]
    assert answers[0] == answers[1] == answers[2]
    assert len(_entries(store, "derive")) == 1
    assert not [p for p in store.rglob("*") if p.is_file() and not p.name.endswith(".entry")]
    # and a fourth, warm, gives the same
    warm = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    assert json.loads(warm.stdout)["accelerations"] == answers[0]


def test_cli_cache_info_and_clear(store, capsys):
    generate_files(reducedmech.load("fourbar"), "numpy")
    (store / "notes.txt").write_text("a file of the user's, not an entry")
    assert main(["cache", "info", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["root"] == str(store)
    assert info["kinds"]["derive"]["entries"] == 2  # the mechanism's and its spanning tree's (augmented route)
    assert info["kinds"]["code"]["entries"] == 1
    assert info["kinds"]["code"]["bytes"] > 1000
    assert main(["cache", "info"]) == 0
    out = capsys.readouterr().out
    assert str(store) in out and "derivations" in out
    assert main(["cache", "clear"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"cleared {store}: 2 derivations") and "1 generated code" in out
    assert not _entries(store, "derive") and not _entries(store, "code")
    assert (store / "notes.txt").is_file()
    assert main(["cache", "clear"]) == 0
    assert "(it was empty)" in capsys.readouterr().out
    assert main(["cache", "purge"]) == 2
    assert "invalid choice" in capsys.readouterr().err
