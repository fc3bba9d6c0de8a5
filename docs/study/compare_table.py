"""The compare table of issue 12: rack seeds 0-9 x {default, calibrated} robot (study/compare/)."""
import json
import sys
from pathlib import Path

root = Path(sys.argv[1] if len(sys.argv) > 1 else "study/compare")
print("| robot | seed | optimal | heuristic | step mm | optimal sweep mm (nominal) | heuristic sweep mm | "
      "within 20 % | clearance mm opt / heu | tip path m opt / heu |")
print("|---|---|---|---|---|---|---|---|---|---|")
for robot in ("default", "calibrated"):
    for seed in range(10):
        f = root / f"{robot}-{seed}" / "comparison.json"
        if not f.exists():
            print(f"| {robot} | {seed} | (not run) | | | | | | | |")
            continue
        t = json.loads(f.read_text())
        m, mr = t["match"], t["matched_runs"]
        nominal = m["optimal"]["nominal_cycle_sweep_radius_m"][-1]
        ro, rh = mr["optimal"]["metrics"].get("sweep_radius_m"), mr["heuristic"]["metrics"].get("sweep_radius_m")
        ok = rh is not None and abs(rh - nominal) <= 0.2 * nominal
        c = t["metrics"]["min_clearance_m"]
        p = t["metrics"]["tip_path_length_m"]
        print(f"| {robot} | {seed} | {t['status']['optimal']} | {t['status']['heuristic']} | "
              f"{m['heuristic']['step_mm']:.2f} | {ro * 1e3:.1f} ({nominal * 1e3:.1f}) | {rh * 1e3:.1f} | "
              f"{'yes' if ok else 'NO'} | {c['optimal'] * 1e3:.1f} / {c['heuristic'] * 1e3:.1f} | "
              f"{p['optimal']:.2f} / {p['heuristic']:.2f} |")
