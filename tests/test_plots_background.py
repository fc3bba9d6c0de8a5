"""``--plots background|wait|none``: the PNGs drawn by a detached writer after the rest of the
plan folder is on disk (planner/output/plot_writer.py), marked by plots.done; failures in
plots.error. Every check of a background folder waits for its marker first."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

from planner.cli.main import main
from planner.output import plot_writer
from planner.output.plot_files import PLOTS_DONE, PLOTS_ERROR, PNG_FILES

ROOT = Path(__file__).resolve().parents[1]
PLAN = ["plan", "--method", "heuristic", "--task", "circumnutate", "--heuristic-sections", "tip",
        "--heuristic-cycles", "1", "--scene", "builtin:iss-rack", "--quiet"]


@pytest.fixture(scope="module")
def folders(tmp_path_factory) -> dict[str, Path]:
    """The same plan written with each --plots mode (background waited for)."""
    base = tmp_path_factory.mktemp("plots")
    out = {}
    for mode in ("background", "wait", "none"):
        out[mode] = base / mode
        assert main([*PLAN, "--out", str(out[mode]), "--plots", mode]) == 0
    assert plot_writer.wait_for_plots(out["background"], timeout_s=300) == "done"
    return out


def test_plan_json_says_how_the_plots_are_written(folders):
    rec = {m: json.loads((f / "plan.json").read_text())["outputs"] for m, f in folders.items()}
    assert rec["background"]["plots"] == {"mode": "background", "state": "pending", "files": list(PNG_FILES),
                                          "done_marker": PLOTS_DONE, "error_file": PLOTS_ERROR}
    assert rec["wait"]["plots"] == {"mode": "wait", "state": "written", "files": list(PNG_FILES),
                                    "done_marker": PLOTS_DONE}  # --plots wait writes plots.done too
    assert rec["none"]["plots"] == {"mode": "none", "state": "none", "files": []}
    assert {r["report"] for r in rec.values()} == {"report.html"}


def test_background_writes_the_same_pngs_and_report_as_wait(folders):
    bg, wait = folders["background"], folders["wait"]
    assert sorted(p.name for p in bg.iterdir()) == sorted(
        ["plan.json", "schedule.csv", "schedule.json", "report.html", PLOTS_DONE, *PNG_FILES])
    for name in PNG_FILES:
        assert (bg / name).read_bytes() == (wait / name).read_bytes(), name
    done = json.loads((bg / PLOTS_DONE).read_text())
    assert done["files"] == list(PNG_FILES) and done["format"] == "tendril-plots/1"
    html = (bg / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(PNG_FILES)
    assert (wait / "report.html").read_text().count("data:image/png;base64,") == len(PNG_FILES)
    assert "data:image/png" not in (folders["none"] / "report.html").read_text()
    assert not (folders["none"] / PLOTS_DONE).exists()


def test_the_schedule_does_not_depend_on_the_plots_mode(folders):
    for name in ("schedule.csv", "schedule.json"):
        blobs = {(f / name).read_bytes() for f in folders.values()}
        assert len(blobs) == 1, name


def test_no_report_writes_neither(tmp_path):
    out = tmp_path / "p"
    assert main([*PLAN, "--out", str(out), "--no-report"]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["plan.json", "schedule.csv", "schedule.json"]
    assert json.loads((out / "plan.json").read_text())["outputs"] == {
        "report": None, "plots": {"mode": "none", "state": "none", "files": []}}


def test_bad_plots_value_is_one_line(tmp_path, capsys):
    assert main([*PLAN, "--out", str(tmp_path / "p"), "--plots", "later"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--plots" in err[0] and "background, wait, none" in err[0]
    assert not (tmp_path / "p").exists()


def test_replanning_a_folder_while_its_writer_runs(tmp_path):
    out = tmp_path / "p"
    assert main([*PLAN, "--out", str(out)]) == 0
    assert main([*PLAN, "--out", str(out), "--plots", "wait"]) == 0  # the old writer's files are ours
    time.sleep(2)  # the old writer has had its chance to (wrongly) write into the new folder
    assert plot_writer.wait_for_plots(out, timeout_s=0) == "done"  # the wait's own marker ...
    assert "load_s" not in json.loads((out / PLOTS_DONE).read_text())["timing"]  # ... not a writer's
    assert {p.name for p in out.iterdir()} >= {"plan.json", *PNG_FILES}
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]


def test_a_failing_writer_leaves_plots_error(tmp_path):
    (tmp_path / "plan.json").write_text("not json\n")
    token = plot_writer.new_token()
    plot_writer.write_job(tmp_path / plot_writer.job_name(token), [], [])
    assert plot_writer.run(tmp_path, token) == plot_writer.EXIT_REPORTED
    text = (tmp_path / PLOTS_ERROR).read_text()
    assert "background plot writer failed" in text and "JSONDecodeError" in text
    assert not (tmp_path / PLOTS_DONE).exists() and not (tmp_path / plot_writer.job_name(token)).exists()
    assert plot_writer.run(tmp_path, token) == 0  # its job is gone: nothing to do


def test_a_writer_that_dies_is_reported_by_its_watcher(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, "executable", "/bin/false")  # "python" that exits 1 at once, writing nothing
    token = plot_writer.new_token()
    plot_writer.write_job(tmp_path / plot_writer.job_name(token), [], [])
    plot_writer.start(tmp_path, token)
    assert plot_writer.wait_for_plots(tmp_path, timeout_s=60) == "error"
    assert "exited with status 1" in (tmp_path / PLOTS_ERROR).read_text()
    assert sorted(p.name for p in tmp_path.iterdir()) == [PLOTS_ERROR]


def test_the_command_returns_before_the_writer_ends_and_holds_no_pipe(tmp_path):
    """A caller reading the command's output (a pipe) sees it end when the command does: the
    writer holds none of its pipes. The parent imports no plotting or mesh library."""
    out = tmp_path / "p"
    code = ("import sys\nfrom planner.cli.main import main\n"
            f"rc = main({[*PLAN, '--out', str(out)]!r})\n"
            "heavy = ('matplotlib', 'trimesh', 'scipy.spatial', 'PIL')\n"
            "print('LOADED', sorted(m for m in heavy if m in sys.modules))\n"
            "sys.exit(rc)\n")
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "LOADED []" in proc.stdout
    assert "plots.done appears" in proc.stdout
    assert plot_writer.wait_for_plots(out, timeout_s=300) == "done"
    modes = {p.name: p.stat().st_mode & 0o777 for p in out.iterdir()}
    assert len(set(modes.values())) == 1, modes  # the writer's files get the user's mode like the others
