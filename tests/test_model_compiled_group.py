"""A group of CasADi functions compiled into one library gives the interpreted functions'
numbers; it is built once, then loaded from the cache; without a compiler it falls back."""

import shutil
import sys

import casadi as ca
import numpy as np

from tendril_model.compiled import compiled_group


def _functions() -> dict[str, ca.Function]:
    x, y = ca.SX.sym("x", 3), ca.SX.sym("y", 2)
    f = ca.sin(x[0]) * ca.exp(x[1]) + x[2] ** 3
    return {"grp_a": ca.Function("grp_a", [x], [f, ca.gradient(f, x)]),
            "grp_b": ca.Function("grp_b", [x, y], [ca.jacobian(ca.vertcat(f, y[0] * x[2], ca.cos(y[1])), x)])}


def test_group_compiles_once_then_loads_and_matches(tmp_path, monkeypatch):
    """Needs the C compiler the README asks for (CI installs gcc)."""
    assert shutil.which("gcc") or shutil.which("cc"), "no C compiler: install gcc (README, Two commands)"
    monkeypatch.setenv("TENDRIL_CACHE", str(tmp_path))
    monkeypatch.delenv("TENDRIL_NO_JIT", raising=False)
    fns = _functions()
    fast, report = compiled_group(fns, "grp")
    assert report.status == "compiled" and report.compile_s > 0
    assert len(list(tmp_path.glob("grp_*.so"))) == 1
    rng = np.random.default_rng(1)
    for _ in range(3):
        x, y = rng.normal(size=3), rng.normal(size=2)
        for a, b in zip(fns["grp_a"](x), fast["grp_a"](x), strict=True):
            np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(fast["grp_b"](x, y).full(), fns["grp_b"](x, y).full(), rtol=1e-14, atol=1e-14)
    assert fast["grp_b"].sparsity_out(0) == fns["grp_b"].sparsity_out(0)
    again, report2 = compiled_group(_functions(), "grp")       # rebuilt the same: the same key
    assert report2.status == "loaded" and report2.key == report.key and report2.compile_s == 0.0
    # a changed formula gets a new library, never the stale one
    x = ca.SX.sym("x", 3)
    changed = {**fns, "grp_a": ca.Function("grp_a", [x], [x[0] ** 2, 2 * x])}
    _, report3 = compiled_group(changed, "grp")
    assert report3.status == "compiled" and report3.key != report.key


def test_group_falls_back_without_a_compiler(tmp_path, monkeypatch):
    monkeypatch.setenv("TENDRIL_CACHE", str(tmp_path))
    monkeypatch.setenv("TENDRIL_NO_JIT", "1")
    fns = _functions()
    out, report = compiled_group(fns, "grp")
    assert report.status == "interpreted" and "TENDRIL_NO_JIT" in report.reason
    assert out["grp_a"] is fns["grp_a"] and not list(tmp_path.iterdir())


def test_group_stays_interpreted_when_the_cache_is_not_writable(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    monkeypatch.setenv("TENDRIL_CACHE", str(blocker / "cache"))
    monkeypatch.delenv("TENDRIL_NO_JIT", raising=False)
    monkeypatch.setenv("CC", sys.executable)   # any program will do: the cache fails before it runs
    fns = _functions()
    out, report = compiled_group(fns, "grp")
    assert report.status == "interpreted" and "not writable" in report.reason
    assert out["grp_b"] is fns["grp_b"]
