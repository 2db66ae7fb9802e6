"""The README's main command, end to end on a short run: scripts/hil demo brings up a bus,
runs the real plant_rt and controller, and writes a run folder with the logs, the learned
state and a report made from the logs alone; a second run gets a folder of its own."""
import os
import pathlib
import subprocess
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from conftest import BUILD, SOURCE  # noqa: E402


def test_hil_demo_writes_a_run_folder_with_a_report(tmp_path):
    out = tmp_path / "run"
    cmd = [str(SOURCE / "scripts" / "hil"), "demo", "--shifts", "2", "--lockstep", "--out", str(out), "--build-dir", str(BUILD)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=SOURCE)
    print(r.stdout[-3000:], r.stderr[-2000:])
    assert r.returncode == 0
    assert "hil: bus" in r.stdout
    assert r.stdout.count(": ok t23 model") == 2
    # lcm-logger in the run's own network namespace records both processes in one log.
    assert "hil: LCM: lcm-logger records" in r.stdout
    import lcm
    channels = {e.channel for e in lcm.EventLog(str(out / "hil.lcmlog"), "r")}
    assert {"PLANT_TRUTH", "ESTIMATOR_STATE", "SHIFT_SUMMARY", "PLANT_TIMING"} <= channels, channels
    for f in ["hil.lcmlog", "candump.log", "learned.json", "plant_effective.toml", "report.md", "traces.mf4",
              "shift_first.png", "learning.png", "plant_truth.csv", "estimator_state.csv", "shift_summary.csv"]:
        assert (out / f).exists(), f
    # The MF4 export opens with asammdf, channels named per trace with SI units.
    from asammdf import MDF
    mdf = MDF(str(out / "traces.mf4"))
    p = mdf.get("plant_truth.onc_chamber_pa")
    assert p.unit == "Pa" and len(p.samples) > 1000 and p.samples.max() > 5e5
    assert mdf.get("estimator_state.x_hat_m").unit == "m"
    header = (out / "plant_truth.csv").read_text().splitlines()[0]
    assert header.startswith("utime,sim_time_us,") and "onc_chamber_pa" in header
    report = (out / "report.md").read_text()
    assert "| shift |" in report and "## Bus" in report and "0x111" in report
    # 'overdue' where the approach ended the fill; L2 the Region-2 stroke the model uses (adapted)
    assert "| F0 N | L2 mm | P_s kPa | fill | Region-3 drive kPa | torque phase |" in report
    rows = [l for l in report.splitlines() if l.startswith("| ") and l.split(" | ")[1] in ("yes", "no")]
    assert rows and all(l.split(" | ")[11] == "clock" for l in rows)  # 25 % pedal: under Region 3's ceiling's margin
    assert all(1.0 < float(l.split(" | ")[7]) < 2.0 for l in rows)  # L2, mm: 1.4 drawn, within its bounds
    assert all(l.split(" | ")[16].rstrip(" |").isdigit() for l in rows)  # energy in whole J, not 1.56e+03
    # The bus log is can-utils text that the project's decoder reads without a rejection.
    dec = subprocess.run([str(BUILD / "protocol" / "chil-proto"), "decode", str(out / "candump.log")], capture_output=True,
                         text=True, timeout=120)
    assert dec.returncode == 0 and '"status":"ok"' in dec.stdout and '"status":"bad' not in dec.stdout
    # Twice: a new folder, nothing overwritten.
    r2 = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=SOURCE)
    assert r2.returncode == 0
    assert (tmp_path / "run-1" / "report.md").exists()
