"""The built model's functions kept on disk (TendrilModel._build_or_load): a model read back
from the cache has exactly the functions of a freshly built one, a changed robot builds anew,
and a damaged file is rebuilt rather than trusted."""

import casadi as ca
import numpy as np

from tendril_model import TendrilModel, load_default_robot, parse_robot


def _functions(m: TendrilModel) -> dict[str, str]:
    out = {}
    for name, value in vars(m).items():
        if isinstance(value, ca.Function):
            out[name] = value.serialize()
        elif isinstance(value, list) and value and isinstance(value[0], ca.Function):
            out[name] = "|".join(f.serialize() for f in value)
    return out


def test_cached_model_equals_built_model(tmp_path, monkeypatch, default_doc) -> None:
    monkeypatch.setenv("TENDRIL_CACHE", str(tmp_path))
    robot = load_default_robot()
    built = TendrilModel(robot)
    files = sorted(tmp_path.glob("model_*.json"))
    assert len(files) == 1
    loaded = TendrilModel(robot)
    assert _functions(loaded) == _functions(built) and len(_functions(built)) >= 16
    assert loaded.prickle_names == built.prickle_names
    np.testing.assert_array_equal(loaded.layout.section, built.layout.section)
    rng = np.random.default_rng(0)
    Q = built.q_reference() + rng.uniform(0.0, 0.05, (20, 9))
    for fn in ("tip_pose", "capsules", "prickles", "strain_jacobian"):
        for x, y in zip(built.evaluate(getattr(built, fn), Q), loaded.evaluate(getattr(loaded, fn), Q), strict=True):
            np.testing.assert_array_equal(x, y)
    # another robot: another file, built from its own description
    default_doc["prickles"]["hook_length_mm"] = default_doc["prickles"]["hook_length_mm"] + 1.0
    other = TendrilModel(parse_robot(default_doc, source="<test>"))
    assert len(sorted(tmp_path.glob("model_*.json"))) == 2
    assert not np.allclose(other.evaluate(other.prickles, Q)[0], built.evaluate(built.prickles, Q)[0])


def test_damaged_cache_is_rebuilt(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("TENDRIL_CACHE", str(tmp_path))
    robot = load_default_robot()
    built = TendrilModel(robot)
    (path,) = tmp_path.glob("model_*.json")
    path.write_text('{"functions": {"tip_pose": "not a function"}}')
    again = TendrilModel(robot)
    assert _functions(again) == _functions(built)
    assert "not a function" not in path.read_text()      # rewritten from the rebuild


def test_cache_dir_is_absolute_for_a_relative_setting(tmp_path, monkeypatch) -> None:
    """FATROP's libraries are linked and loaded from a temporary working directory, so a
    relative TENDRIL_CACHE must mean the folder relative to where the command started."""
    from tendril_model.compiled import cache_dir

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("TENDRIL_CACHE", "rel")
    assert cache_dir() == tmp_path / "rel" and cache_dir().is_absolute()
