"""``--attachable`` marks scene objects as bars, and a feature that cannot be hooked is
refused with its reason (its diameter against the hookable range), issue 13 part 2."""

from pathlib import Path

from planner.cli.main import main
from planner.options import load_plan_scene

DATA = Path(__file__).resolve().parent / "data"
BOOKSHELF = DATA / "shared" / "external" / "motion_bench_maker" / "bookshelf" / "scene_thin.yaml"
ONE_BAR = DATA / "optimal_one_bar.toml"


def _unmarked_bar(tmp_path: Path) -> Path:
    """The one-bar scene with its bar not tagged attachable."""
    text = ONE_BAR.read_text().replace("attachable = true\n", "attachable = false\n")
    path = tmp_path / "bar_untagged.toml"
    path.write_text(text)
    return path


def test_attachable_marks_an_untagged_bar(tmp_path: Path) -> None:
    scene_file = _unmarked_bar(tmp_path)
    assert load_plan_scene(str(scene_file)).attachable_features() == []
    feats = load_plan_scene(str(scene_file), attachable="bar").attachable_features()
    assert [f.id for f in feats] == ["bar"] and abs(feats[0].diameter_m - 0.013) < 1e-9


def test_a_too_thick_object_is_refused_with_its_diameter(tmp_path: Path, capsys) -> None:
    assert BOOKSHELF.exists()
    code = main(["plan", "--scene", str(BOOKSHELF), "--task", "attach", "--attachable", "Can5", "--quiet",
                 "--out", str(tmp_path / "p")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and "60.0 mm" in err[-1] and "8-30 mm" in err[-1] and "Can5" in err[-1]
    assert not (tmp_path / "p").exists()


def test_feature_without_attachables_says_why(tmp_path: Path, capsys) -> None:
    code = main(["plan", "--scene", str(BOOKSHELF), "--task", "attach", "--feature", "Can5", "--quiet",
                 "--out", str(tmp_path / "p")])
    err = capsys.readouterr().err
    assert code == 1 and "'Can5' is 60.0 mm thick" in err and "8-30 mm" in err
