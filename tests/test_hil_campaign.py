"""scripts/hil campaign on a tiny manifest: every run lands in the folder, the JSON
summary counts add up, and a bad manifest is refused naming the line and the key."""
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BUILD = Path(os.environ.get("CHIL_BUILD_DIR", ROOT / "build/default"))


def campaign(tmp_path, manifest_lines, *extra):
    m = tmp_path / "manifest.jsonl"
    m.write_text("\n".join(manifest_lines) + "\n")
    return subprocess.run([str(ROOT / "scripts/hil"), "campaign", "--manifest", str(m), "--shifts", "4", "--jobs", "2",
                           "--out", str(tmp_path / "out"), "--build-dir", str(BUILD), *extra],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)


def test_campaign_writes_runs_summary_and_report(tmp_path):
    lines = ['{"plant": "plant_rt/config/nominal.toml", "k1": 0.5, "k2": 2.0}',
             '# a comment line',
             '{"plant": "plant_rt/config/offnominal/x_max_plus10.toml", "k1": 1.0, "k2": 1.0}',
             '{"plant": "plant_rt/config/nominal.toml", "baseline": true}']
    p = campaign(tmp_path, lines)
    print(p.stdout[-2000:], p.stderr[-2000:])
    assert p.returncode == 0, p.stderr
    out = tmp_path / "out"
    runs = sorted((out / "runs").glob("*.json"))
    assert len(runs) == 3
    first = json.loads(runs[0].read_text())
    assert first["strategy"] == "adaptive" and len(first["shifts"]) == 4
    # The initial condition reached the controller: K1 started at half the calibration's, and
    # the first update moves it by at most the adapter's max_step (50 %) from there.
    assert 0.25 - 1e-9 <= first["shifts"][0]["k1"] / 1.76e-10 <= 0.75 + 1e-9
    s = json.loads((out / "summary.json").read_text())
    assert set(s["plants"]) == {"nominal", "x_max_plus10"}
    assert s["plants"]["nominal"]["runs"] == 1 and s["plants"]["x_max_plus10"]["runs"] == 1
    for p_ in s["plants"].values():
        assert 0 <= p_["converged"] <= p_["runs"]
        assert p_["rejected_frames"] == 0
    assert s["plants"]["nominal"]["quality"]["baseline"]["shift_time_s"] > 0.3
    # Quality from the plant's truth rides beside the controller's own figures.
    for r in runs:
        for sh in json.loads(r.read_text())["shifts"]:
            assert 10 < sh["true_torque_dip_nm"] < 150 and 0 < sh["true_torque_peak_nm"] < 300
            assert 200 < sh["true_clutch_energy_j"] < 5000
            # The Region-3 drive's margin on the shifts it drove (null on the others, and on
            # every baseline shift), within the configured 120 kPa.
            assert sh["region3_drive_pa"] is None or 0 < sh["region3_drive_pa"] <= 120e3
            assert isinstance(sh["fill_overdue"], bool)
        if json.loads(r.read_text())["strategy"] == "baseline":
            assert all(sh["region3_drive_pa"] is None for sh in json.loads(r.read_text())["shifts"])
    d = s["plants"]["nominal"]["learned_minus_baseline"]["true_torque_dip_nm"]
    assert d["se"] > 0 and abs(d["diff"]) < 30
    report = (out / "report.md").read_text()
    assert "thesis 56 %" in report and "thesis 57 %" in report
    assert "After learning minus the baseline" in report
    assert "| energy J | of it, off-going held J | early slips % | speed change ms |" in report
    assert "| boost end ms | Region-3 drive kPa | early slips |" in report
    # Every shift of a real run carries the record the early slips are counted from.
    assert s["plants"]["nominal"]["quality"]["baseline"]["ofg_slipped_early"] is not None
    assert "| t23 late | fills overdue |" in report
    assert "| plant | K1 across runs | K1 in a run | K2 across runs | K2 in a run |" in report
    n = s["plants"]["nominal"]
    assert n["settled"]["k1"]["across_runs_iqr"] is None  # one run: no quartiles
    assert n["detection_abs_error_s"]["t23_late_shifts"] <= n["detection_abs_error_s"]["t23_shifts"] <= 4
    assert 0 <= n["fills_overdue"] <= 4
    assert s["plants"]["nominal"]["quality"]["baseline"]["region3_driven_share"] == 0


def test_bad_manifest_is_refused_with_line_and_key(tmp_path):
    p = campaign(tmp_path, ['{"plant": "plant_rt/config/nominal.toml"}', '{"plant": "plant_rt/config/nominal.toml", "k3": 1}'])
    assert p.returncode == 2
    assert "manifest.jsonl:2" in p.stderr and "k3" in p.stderr
    p = campaign(tmp_path, ['{"plant": "no/such.toml"}'])
    assert p.returncode == 2 and "no/such.toml" in p.stderr and "not found" in p.stderr
    p = campaign(tmp_path, ['{"plant": "plant_rt/config/nominal.toml", "k1": -1}'])
    assert p.returncode == 2 and "k1" in p.stderr
    p = campaign(tmp_path, ['{"plant": "plant_rt/config/nominal.toml", "pedal": 0}'])
    assert p.returncode == 2 and "manifest.jsonl:1" in p.stderr and "pedal" in p.stderr
    p = campaign(tmp_path, ['{"plant": "plant_rt/config/nominal.toml"}'], "--pedals", "20,x")
    assert p.returncode == 2 and "--pedals" in p.stderr
    p = campaign(tmp_path, ['{"plant": "plant_rt/config/nominal.toml"}'], "--pedals", "20", "--", "--pedal", "30")
    assert p.returncode == 2 and "give one" in p.stderr
    assert not (tmp_path / "out").exists()  # nothing written for a refused manifest


def test_a_campaign_across_pedals_reports_each_plant_at_each_pedal(tmp_path):
    lines = ['{"plant": "plant_rt/config/nominal.toml"}', '{"plant": "plant_rt/config/nominal.toml", "baseline": true}',
             '{"plant": "plant_rt/config/nominal.toml", "pedal": 30}']
    p = campaign(tmp_path, lines[:2], "--pedals", "20,40")
    assert p.returncode == 0, p.stderr
    out = tmp_path / "out"
    s = json.loads((out / "summary.json").read_text())
    assert set(s["plants"]) == {"nominal @ 20 %", "nominal @ 40 %"}
    assert all(v["runs"] == 1 and v["quality"]["baseline"]["shift_time_s"] > 0.3 for v in s["plants"].values())
    runs = [json.loads(r.read_text()) for r in (out / "runs").glob("*.json")]
    assert sorted(r["plant_pedal"] for r in runs) == [0.2, 0.2, 0.4, 0.4]
    at40 = [sh for r in runs if r["plant_pedal"] == 0.4 for sh in r["shifts"]]
    assert all(sh["torque_phase_to_plates"] for sh in at40)  # ~84 N m: twice Region 3's ceiling
    report = (out / "report.md").read_text()
    assert "| nominal @ 40 % |" in report and "\nnominal: " in report and "off-nominal: " not in report  # both rows nominal
    assert "Pedal: 20 %, 40 %." in report
    # A manifest line's own pedal.
    (tmp_path / "one").mkdir()
    p = campaign(tmp_path / "one", lines[2:])
    assert p.returncode == 0, p.stderr
    assert set(json.loads((tmp_path / "one" / "out" / "summary.json").read_text())["plants"]) == {"nominal @ 30 %"}


def test_arguments_after_a_double_dash_reach_every_run(tmp_path):
    lines = ['{"plant": "plant_rt/config/nominal.toml", "k1": 0.5, "k2": 2.0}']
    # --max-step 0.01: theta0 can move 1 % per update, so after 4 shifts K1 is still ~0.5x.
    p = campaign(tmp_path, lines, "--", "--max-step", "0.01", "--window", "1")
    assert p.returncode == 0, p.stderr
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["tool_args"] == ["--max-step", "0.01", "--window", "1"]
    assert s["controller"]["adapter_window_shifts"] == 1
    report = (tmp_path / "out" / "report.md").read_text()
    assert "the baseline's boost 100 ms, stroke pressure 140 kPa, fill 160 ms" in report
    assert "its integral waiting for the contact: after_approach" in report
    assert ("Region-3 drive 120 kPa (down 15 / up 1 kPa per driven shift), 100 kPa where the turbine torque is below "
            "Region 3's ceiling less 10 N m, its trust within 5 degC of oil, kept in "
            "cells 5 degC apart, its floor held until the model puts t34 50 ms past the off-going release, speed change "
            "250 ms (the reference re-aimed at its start), then planned over 275 ms from the re-aim with the converter's "
            "turbine torque "
            "in the feed-forward (the ratio integral leaking over 30 ms), a phase run on to the plates pushed with the "
            "off-going capacity plus 70 N m and, adaptive, handed over 5 ms before the model's trusted t34, "
            "first fill 105 ms then 200 kPa") in report
    assert "adapter window 1 shifts" in report and "campaign_run arguments: `--max-step 0.01 --window 1`" in report
    run = json.loads(next((tmp_path / "out" / "runs").glob("*.json")).read_text())
    assert abs(run["shifts"][-1]["k1"] / 1.76e-10 - 0.5) < 0.5 * 0.05
    # The plant's truth of the off-going clutch's breakaway after t34 (at 80 degC it lets go
    # within a few ms of the plates). The plant records the first slip, so a shift whose
    # off-going clutch slips for a moment before the plates (1.6 rad/s for 20 ms, 64 ms early,
    # traced on the third shift here) and locks again records that.
    assert all(s["tie_up_s"] is not None for s in run["shifts"])
    assert sum(abs(s["tie_up_s"]) < 0.01 for s in run["shifts"]) >= 3
    # Each shift records its boost and where it ended against the plant's contact.
    for sh in run["shifts"]:
        assert 0.05 < sh["boost_time_s"] < 0.25
        assert abs(sh["over_boost_s"] - (sh["boost_time_s"] - sh["fill_delay_s"])) < 1e-9
    # A flag campaign_run does not know fails each run with its message, not silently.
    (tmp_path / "b").mkdir()
    p = campaign(tmp_path / "b", lines, "--", "--no-such-flag")
    assert p.returncode != 0 and "no-such-flag" in (p.stdout + p.stderr)


def run_one(*args):
    return subprocess.run([str(BUILD / "controller/campaign_run"), "--plant", "plant_rt/config/nominal.toml", "--shifts", "1",
                           *args], cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_campaign_run_reads_the_controller_config_and_its_options_override_it(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[loops]\ntorque_phase = "30 ms"\nofg_margin = 1.05\nregion3_drive = "50 kPa"\n'
                   'region3_drive_step_down = "10 kPa"\ntorque_pi_waits_for_contact = "always"\n'
                   'region3_drive_below_ceiling_margin = "-5 Nm"\n'
                   '[adapter]\nwindow_shifts = 4\njacobian = "rls"\ntemperature_group = "3 degC"\n'
                   '[shaper]\nbaseline_fill = "170 ms"\ncap_follows_temperature = false\n')
    r = run_one("--config", str(cfg), "--torque-phase", "0.045")
    assert r.returncode == 0, r.stderr
    c = json.loads(r.stdout)["controller"]
    assert c["config"] == str(cfg)
    assert c["torque_phase_s"] == 0.045  # the command line's
    assert c["ofg_margin"] == 1.05 and c["adapter_window_shifts"] == 4 and c["adapter_jacobian"] == "rls"  # the file's
    assert c["baseline_fill_s"] == 0.17 and c["region3_drive_pa"] == 50e3 and c["region3_drive_step_down_pa"] == 10e3
    assert c["torque_pi_waits_for_contact"] == "always"
    assert c["region3_drive_below_ceiling_margin_nm"] == -5.0  # negative: above the ceiling by up to 5 N m
    assert c["adapter_temperature_group_c"] == 3 and c["cap_follows_temperature"] is False
    # Without a config, the controller's defaults.
    d = json.loads(run_one().stdout)["controller"]
    assert d["config"] is None and d["adapter_window_shifts"] == 8 and d["adapter_jacobian"] == "kalman"
    assert d["baseline_fill_s"] == 0.16 and d["baseline_boost_s"] == 0.1 and d["torque_pi_waits_for_contact"] == "after_approach"
    assert d["boost_cap_from_approach"] is True
    assert d["to_plates_on_model_t34"] is True and d["to_plates_model_lead_s"] == 0.005
    assert d["adapter_temperature_group_c"] == 5 and d["cap_follows_temperature"] is True


def test_campaign_run_runs_each_shift_at_its_scheduled_oil_temperature():
    r = run_one("--oil-temps", "95,110")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["plant_oil_temperatures_c"] == [95, 110] and out["shifts"][0]["oil_temperature_c"] == 95
    assert json.loads(run_one().stdout)["plant_oil_temperatures_c"] == [80]  # the plant config's oil
    bad = run_one("--oil-temps", "95,200")
    assert bad.returncode != 0 and "--oil-temps" in bad.stderr


def test_campaign_run_refuses_a_bad_controller_config_naming_the_line(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[loops]\n\nofg_margin = 0.9\n[strategy]\nadaptive = "yes"\n')
    r = run_one("--config", str(cfg))
    assert r.returncode == 2
    assert f"{cfg}:5: strategy.adaptive must be true or false" in r.stderr, r.stderr
    cfg.write_text('[loops]\nofg_margin = 0.9\n')
    r = run_one("--config", str(cfg))
    assert r.returncode == 2 and "loops.ofg_margin must be at least 1" in r.stderr, r.stderr
    # The command line holds the same rule.
    r = run_one("--ofg-margin", "0.9")
    assert r.returncode != 0 and "--ofg-margin" in r.stderr and "not in range" in r.stderr, r.stderr


def synthetic_run(strategy, dips, over_boost_s=None, k1=None):
    over_boost_s = over_boost_s or [-0.004] * len(dips)
    k1 = k1 or [1.76e-10] * len(dips)
    shifts = [{"aborted": False, "k1": k, "k2": 1.01e-7, "f0_n": 920.0, "det_err_t23_s": 0.001,
               "det_err_t34_s": 0.001, "shift_time_s": 0.5, "fill_delay_s": 0.12, "true_torque_dip_nm": d,
               "true_torque_peak_nm": 140.0, "turbine_flare_radps": 4.0, "true_clutch_energy_j": 1700.0,
               "torque_dip_nm": d, "over_boost_s": ob} for d, ob, k in zip(dips, over_boost_s, k1)]
    return {"plant": "plant_rt/config/nominal.toml", "strategy": strategy, "converged": True, "converged_truth": True,
            "shifts_to_converge": 3, "plant_f0_n": 920.0, "rejected_frames": 0, "shifts": shifts}


def test_the_dip_tail_counts_shifts_clearly_rougher_than_the_baseline_worst():
    sys.path.insert(0, str(ROOT / "scripts"))
    import hil_campaign as h
    results = [synthetic_run("baseline", [40.0, 42.0, 41.0]),
               synthetic_run("adaptive", [80.0, 60.0, 46.0, 41.0],    # two beyond 42 * 1.1 = 46.2
                             [0.025, 0.008, -0.002, -0.004]),           # the first shift over-boosted
               synthetic_run("adaptive", [46.1, 40.0, 40.0, 40.0])]   # none: within the margin
    t = h.summarise(results)["nominal"]["dip_tail"]
    assert t["baseline_max_nm"] == 42.0 and abs(t["harsh_nm"] - 46.2) < 1e-9
    assert t["first_max_nm"] == 80.0 and t["runs_first_beyond_baseline"] == 1
    assert t["shifts_beyond_baseline"] == {"median": 1.0, "max": 2, "total": 2}
    report = h.report(h.summarise(results), [], 4, 1.0)
    assert "| nominal | 42.0 | 46.2 | 80.0 | 80.0 | 1 of 2 | 1 / 2 / 2 | 25.0 |" in report
    # The boost's end against the contact rides in the quality table (learned: the last shifts).
    q = h.summarise(results)["nominal"]["quality"]
    assert abs(q["adaptive_first"]["over_boost_s"] - (0.025 - 0.004) / 2) < 1e-12
    assert "| boost end ms |" in report


def test_early_off_going_slips_are_a_share_of_the_shifts_learned_against_the_baseline():
    """A shift whose off-going clutch slipped forward (a flare) before its breakaway into the
    speed change counts as an early slip; the tables give shares, and runs that predate the
    record give none."""
    sys.path.insert(0, str(ROOT / "scripts"))
    import hil_campaign as h

    def with_slips(strategy, early):
        r = synthetic_run(strategy, [40.0] * len(early))
        for s, e in zip(r["shifts"], early):
            s["true_breakaway_s"] = 0.280
            s["true_ofg_first_slip_s"] = 0.215 if e else 0.280
        return r

    base = with_slips("baseline", [True, False, False, False] * 5)   # 5 of 20
    learned = with_slips("adaptive", [False] * 20)
    p = h.summarise([base, learned])["nominal"]
    assert p["quality"]["baseline"]["ofg_slipped_early"] == 0.25
    assert p["quality"]["adaptive_learned"]["ofg_slipped_early"] == 0.0
    d = p["learned_minus_baseline"]["ofg_slipped_early"]
    assert abs(d["diff"] + 0.25) < 1e-12 and d["se"] > 0
    report = h.report(h.summarise([base, learned]), [], 20, 1.0)
    assert "| early slips |" in report and "| - | 25.0 % |" in report  # the drive not recorded
    assert f"| -25.0 +- {200 * d['se']:.1f} (better) |" in report
    # The input runs are not changed, and old runs (no first-slip record) give no share.
    assert "ofg_slipped_early" not in base["shifts"][0]
    old = [synthetic_run("baseline", [40.0] * 4), synthetic_run("adaptive", [40.0] * 4)]
    q = h.summarise(old)["nominal"]
    assert q["quality"]["baseline"]["ofg_slipped_early"] is None and q["learned_minus_baseline"]["ofg_slipped_early"] is None


def test_settled_k_compares_the_runs_medians_by_quartiles_and_one_runs_wander():
    sys.path.insert(0, str(ROOT / "scripts"))
    import hil_campaign as h
    dips = [40.0] * 4
    results = [synthetic_run("baseline", dips),
               # Settled (median) K1 1.0, 1.2, 1.5 (x 1e-10); the third run's last shift is an
               # excursion to 3.0 that decides the last-shift spread, not the settled one.
               synthetic_run("adaptive", dips, k1=[1.0e-10, 1.1e-10, 0.9e-10, 1.0e-10]),
               synthetic_run("adaptive", dips, k1=[1.2e-10] * 4),
               synthetic_run("adaptive", dips, k1=[1.5e-10, 1.5e-10, 1.5e-10, 3.0e-10])]
    p = h.summarise(results)["nominal"]
    assert abs(p["converged_k1_spread"] - 2.0) < 1e-9  # 3.0 / 1.0 - 1: the excursion
    k1 = p["settled"]["k1"]
    assert abs(k1["across_runs_iqr"] - (1.35 / 1.1 - 1)) < 1e-9  # inclusive quartiles of 1.0, 1.2, 1.5
    # One run's own wander: 1.1 / 0.9 - 1, 0, 3.0 / 1.5 - 1; their median is the first.
    assert abs(k1["in_a_run_median"] - (1.1 / 0.9 - 1)) < 1e-9
    assert p["settled"]["k2"] == {"across_runs_iqr": 0.0, "in_a_run_median": 0.0}
    report = h.report(h.summarise(results), [], 4, 1.0)
    assert "| nominal | 22.7 % | 22.2 % | 0.0 % | 0.0 % |" in report


def test_the_settings_line_names_the_torque_pis_wait_old_records_included():
    sys.path.insert(0, str(ROOT / "scripts"))
    import hil_campaign as h
    base = {"torque_phase_s": 0.04, "torque_law_min_s": 0.05, "ofg_margin": 1.15, "adapter_window_shifts": 8,
            "adapter_k_prior_s": 0.01, "adapter_jacobian": "kalman"}
    line = h.settings_line(dict(base, torque_pi_waits_for_contact="after_approach"), [])
    assert "its law held to 50 ms, its integral waiting for the contact: after_approach, off-going margin" in line
    # Runs recorded before the wait had three modes wrote true / false.
    assert "waiting for the contact: always" in h.settings_line(dict(base, torque_pi_waits_for_contact=True), [])
    assert "waiting for the contact: never" in h.settings_line(dict(base, torque_pi_waits_for_contact=False), [])
    assert "waiting" not in h.settings_line(base, [])
    assert "window fitted per 5 degC of oil" in h.settings_line(dict(base, adapter_temperature_group_c=5.0), [])
    assert "per" not in h.settings_line(dict(base, adapter_temperature_group_c=0.0), []).split("Jacobian")[1]
    assert "caps not scaled" in h.settings_line(dict(base, cap_follows_temperature=False), [])
    cells = dict(base, region3_drive_pa=100e3, region3_drive_oil_band_c=5.0, region3_drive_cell_c=5.0)
    assert "its trust within 5 degC of oil, kept in cells 5 degC apart" in h.settings_line(cells, [])
    assert "cells" not in h.settings_line(base, [])  # runs from before session 15
    assert "below Region 3's ceiling" not in h.settings_line(cells, [])  # runs from before session 29
    bound = dict(cells, region3_drive_below_ceiling_pa=80e3)
    assert "80 kPa where the turbine torque is below Region 3's ceiling," in h.settings_line(bound, [])  # before session 31
    assert "80 kPa where the turbine torque is below Region 3's ceiling less 10 N m" in h.settings_line(
        dict(bound, region3_drive_below_ceiling_margin_nm=10.0), [])
    timed = dict(cells, region3_drive_after_release_s=0.04)
    assert "its floor held until the model puts t34 40 ms past the off-going release" in h.settings_line(timed, [])
    assert "off-going release" not in h.settings_line(dict(cells, region3_drive_after_release_s=0.0), [])
    assert "off-going release" not in h.settings_line(cells, [])  # runs from before session 16
    first = dict(base, first_boost_cap_s=0.105, approach_pa=200e3, speed_change_s=0.25)
    assert "off-going margin 1.15, speed change 250 ms, first fill 105 ms" in h.settings_line(first, [])
    reaimed = h.settings_line(dict(base, speed_change_s=0.25, speed_change_reaim=True), [])
    assert "speed change 250 ms (the reference re-aimed at its start)" in reaimed
    assert "speed change" not in h.settings_line(base, [])  # runs from before session 17
    plates = dict(base, ofg_overpower=2.0, ofg_overpower_margin_nm=70.0)
    assert "pushed with the off-going capacity plus 70 N m," in h.settings_line(plates, [])  # session 31
    assert "pushed with 2 times the off-going capacity," in h.settings_line(dict(plates, ofg_overpower_margin_nm=0.0), [])
    on_model = dict(plates, to_plates_on_model_t34=True, to_plates_model_lead_s=0.005)
    assert "plus 70 N m and, adaptive, handed over 5 ms before the model's trusted t34" in h.settings_line(on_model, [])
    assert "handed over" not in h.settings_line(dict(on_model, to_plates_on_model_t34=False), [])
    assert "pushed" not in h.settings_line(base, [])  # runs from before session 31
    converter = dict(base, speed_change_s=0.25, speed_change_reaim=True, speed_change_ff="converter",
                     speed_change_plan_s=0.0, ratio_integral_leak_s=0.03)
    assert ("(the reference re-aimed at its start), then planned over 250 ms with the converter's turbine torque"
            in h.settings_line(converter, []))  # a plan of 0: the speed change's own time
    assert "converter" not in h.settings_line(dict(converter, speed_change_ff="frozen"), [])
    assert "from the re-aim" not in h.settings_line(converter, [])  # runs from before session 29
    assert ("then planned over 275 ms from the re-aim with the converter's"
            in h.settings_line(dict(converter, speed_change_plan_s=0.275, speed_change_plan_from_reaim=True), []))
    assert "converter" not in reaimed  # runs from before session 28


def test_the_oil_line_names_each_schedule():
    sys.path.insert(0, str(ROOT / "scripts"))
    import hil_campaign as h
    assert h.oil_line([{"plant_oil_temperatures_c": [80.0]}]) == "Plant oil: 80 degC throughout."
    line = h.oil_line([{"plant_oil_temperatures_c": [80.0, 95.0, 110.0]}, {"plant_oil_temperatures_c": [80.0]}])
    assert line == "Plant oil: 80 degC throughout; 80 / 95 / 110 degC, a shift each in turn."
    assert h.oil_line([{}]) == "Plant oil: not recorded by these runs."
    pedals = [{"plant_oil_temperatures_c": [80.0], "plant_pedal": 0.4}, {"plant_oil_temperatures_c": [80.0], "plant_pedal": 0.2}]
    assert h.oil_line(pedals) == "Plant oil: 80 degC throughout. Pedal: 20 %, 40 %."


def test_campaign_run_holds_the_pedal_it_is_given():
    r = run_one("--pedal", "40")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["plant_pedal"] == 0.4 and out["shifts"][0]["torque_phase_to_plates"] is True
    d = json.loads(run_one().stdout)
    assert d["plant_pedal"] == 0.25 and d["shifts"][0]["torque_phase_to_plates"] is False  # the plant config's
    bad = run_one("--pedal", "0")
    assert bad.returncode != 0 and "--pedal" in bad.stderr


def test_learned_against_the_baseline_is_also_compared_in_the_same_oil():
    """A warm-up's learned shifts are all hot while the baseline's span the warm-up: pooled,
    the learned shifts look better only because hot oil fills faster. Per oil bin the
    comparison is like for like."""
    sys.path.insert(0, str(ROOT / "scripts"))
    import hil_campaign as h

    def warm_up(strategy, dip_at):
        r = synthetic_run(strategy, [0.0] * 20)
        for i, s in enumerate(r["shifts"]):
            s["oil_temperature_c"] = 80.0 if i < 10 else 110.0
            s["true_torque_dip_nm"] = dip_at(s["oil_temperature_c"]) + (0.5 if i % 2 else -0.5)
        return r

    # Hot oil dips 10 N m less in both strategies; learned is 1 N m deeper than the baseline
    # in each oil, yet 4 N m shallower pooled (its last ten shifts are all at 110 degC).
    results = [warm_up("baseline", lambda t: 50.0 - (t - 80) / 3), warm_up("adaptive", lambda t: 51.0 - (t - 80) / 3)]
    s = h.summarise(results)["nominal"]
    assert abs(s["learned_minus_baseline"]["true_torque_dip_nm"]["diff"] - (-4.0)) < 1e-9
    rows = s["learned_minus_baseline_by_oil"]
    assert [r["oil_c"] for r in rows] == [110.0]  # the learned shifts' only oil
    assert rows[0]["learned_shifts"] == 10 and rows[0]["baseline_shifts"] == 10
    assert abs(rows[0]["true_torque_dip_nm"]["diff"] - 1.0) < 1e-9
    report = h.report(h.summarise(results), [], 20, 1.0)
    assert "## After learning minus the baseline, in the same oil (5 degC bins)" in report
    assert "| nominal | 110 | 10 / 10 | - | - | 1.0 +- 0.5 (worse) |" in report  # drive, tie-up not recorded
    assert "| fills overdue | tie-up p50 / p95 |" in report and "| - | - |\n" in report
    for i, sh in enumerate(results[1]["shifts"]):
        sh["region3_drive_pa"] = 90e3 if i % 3 == 0 else None  # on in 3 of the last ten (12, 15, 18)
        sh["tie_up_s"] = 0.001 * i if i >= 10 else 0.0  # the hot shifts 10-19 ms
    s = h.summarise(results)["nominal"]
    assert s["learned_minus_baseline_by_oil"][0]["region3_driven_share"] == 0.3
    assert abs(s["learned_minus_baseline_by_oil"][0]["tie_up_p95_s"] - 0.019) < 1e-12  # the learned shifts' own
    d = s["detection_abs_error_s"]
    assert abs(d["tie_up_p95"] - 0.019) < 1e-12 and abs(d["tie_up_p50"] - 0.005) < 1e-12  # all twenty shifts
    report = h.report(h.summarise(results), [], 20, 1.0)
    assert "| nominal | 110 | 10 / 10 | 30 % | 19.0 | 1.0 +- 0.5 (worse) |" in report
    assert "| 5.0 / 19.0 ms |" in report
    # At one oil there is nothing to split: no table.
    one = [synthetic_run("baseline", [40.0] * 4), synthetic_run("adaptive", [40.0] * 4)]
    assert h.summarise(one)["nominal"]["learned_minus_baseline_by_oil"] is None
    assert "in the same oil" not in h.report(h.summarise(one), [], 4, 1.0)


def test_the_report_is_made_again_from_run_folders_into_a_new_one(tmp_path):
    """--report-from pools the runs/*.json of campaign folders (a campaign spread over
    machines, or an old one under the current report) into a new folder, overwriting
    nothing; a file that is not a run result is refused naming it."""
    pieces = []
    for k, runs in enumerate([[synthetic_run("baseline", [40.0] * 4)],
                              [synthetic_run("adaptive", [45.0, 42.0, 41.0, 40.0])] * 2]):
        d = tmp_path / f"piece{k}"
        (d / "runs").mkdir(parents=True)
        for i, r in enumerate(runs):
            (d / "runs" / f"{i:04d}.json").write_text(json.dumps(r) + "\n")
        pieces.append(d)
    (pieces[0] / "report.md").write_text("the old report\n")
    hil = [str(ROOT / "scripts/hil"), "campaign", "--report-from", *map(str, pieces)]
    p = subprocess.run([*hil, "--out", str(tmp_path / "pooled")], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert p.returncode == 0, p.stderr
    s = json.loads((tmp_path / "pooled" / "summary.json").read_text())
    assert s["plants"]["nominal"]["runs"] == 2 and s["shifts_per_run"] == 4 and s["wall_s"] is None
    report = (tmp_path / "pooled" / "report.md").read_text()
    assert "2 adaptive runs of 4 shifts (re-made from their run files)." in report
    assert (pieces[0] / "report.md").read_text() == "the old report\n"  # the sources are left as they were
    # The same --out again: a new folder beside it, the first kept.
    p = subprocess.run([*hil, "--out", str(tmp_path / "pooled")], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and (tmp_path / "pooled-1" / "report.md").is_file(), p.stderr
    (pieces[1] / "runs" / "0009.json").write_text("{not json")
    p = subprocess.run([*hil, "--out", str(tmp_path / "bad")], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "0009.json: not a run result" in p.stderr, p.stderr
    assert not (tmp_path / "bad").exists()
    p = subprocess.run([*hil[:3], str(tmp_path)], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "no runs/*.json (not a campaign folder)" in p.stderr, p.stderr


def test_campaign_run_traces_the_shift_and_splits_its_energy_at_the_breakaway(tmp_path):
    """--trace writes every tick of the shift; the energy the run reports is that trace's
    integral, and its part while the off-going clutch held is the trace's up to the breakaway."""
    import csv
    trace = tmp_path / "t.csv"
    r = subprocess.run([str(BUILD / "controller/campaign_run"), "--plant", "plant_rt/config/nominal.toml", "--shifts", "2",
                        "--trace", str(trace)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    shifts = json.loads(r.stdout)["shifts"]
    rows = list(csv.DictReader(trace.open()))
    assert {int(x["shift"]) for x in rows} == {0, 1}
    for sh in shifts:
        mine = [x for x in rows if int(x["shift"]) == sh["index"]]
        phases = [int(x["phase"]) for x in mine]
        assert phases == sorted(phases) and phases[0] == 1 and phases[-1] == 5  # boost .. lock-up, in order
        e = [abs(float(x["onc_torque_nm"]) * float(x["onc_slip_radps"])) * 0.002 for x in mine]
        held = [abs(float(x["ofg_slip_radps"])) < 1.0 for x in mine]
        # The trace's figures are rounded to 0.01 (1687.48 against 1687.50 J, 225.199 / 225.201 seen).
        assert abs(sum(e) - sh["true_clutch_energy_j"]) < 1e-3 * sh["true_clutch_energy_j"]
        assert abs(sum(v for v, h in zip(e, held) if h) - sh["true_clutch_energy_ofg_held_j"]) < 1.0
        assert 0 < sh["true_clutch_energy_to_inertia_j"] < sh["true_clutch_energy_ofg_held_j"] < sh["true_clutch_energy_j"]
        # The plant's events in order from the shift's start: plates, breakaway (within a few
        # ms of each other either way), lock-up.
        assert 0.1 < sh["true_t34_s"] < sh["true_lockup_s"] and abs(sh["true_breakaway_s"] - sh["true_t34_s"]) < 0.02
        assert abs(sh["true_speed_change_s"] - (sh["true_lockup_s"] - sh["true_breakaway_s"])) < 1e-9
        # What the controller saw and concluded: the detected t34 as the run reports it, set
        # once and kept; the model at the plates; the off-going slip from the speed frames
        # within their noise of the truth (edge jitter and tooth spacing: ~1-2 rad/s).
        det = [float(x["detected_t34_s"]) for x in mine]
        first = next(i for i, v in enumerate(det) if v >= 0)
        assert all(v < 0 for v in det[:first]) and len(set(det[first:])) == 1
        assert abs(det[first] - (sh["true_t34_s"] + sh["det_err_t34_s"])) < 1e-4
        assert int(mine[-1]["model_region"]) == 4 and float(mine[-1]["model_x_m"]) == 0
        seen_err = [abs(float(x["seen_ofg_slip_radps"]) - float(x["ofg_slip_radps"])) for x in mine]
        assert sorted(seen_err)[len(seen_err) // 2] < 2.0, sorted(seen_err)[len(seen_err) // 2]
        # The off-going clutch's chamber and capacity: slipping, it carries its capacity;
        # released at the hand-over, its chamber only drains from there.
        slipping = [x for x in mine if abs(float(x["ofg_slip_radps"])) >= 1.0]
        assert slipping and all(abs(abs(float(x["ofg_torque_nm"])) - float(x["ofg_capacity_nm"])) < 0.02 for x in slipping)
        chamber = [float(x["ofg_chamber_pa"]) for x in mine if int(x["phase"]) >= 4]
        assert chamber[0] > chamber[-1] and all(b <= a + 1.0 for a, b in zip(chamber, chamber[1:]))
    bad = run_one("--trace", str(tmp_path / "no" / "such" / "t.csv"))
    assert bad.returncode == 2 and "--trace" in bad.stderr


def test_two_campaigns_are_compared_plant_by_plant(tmp_path):
    """--compare REF NEW: each plant's figures side by side, a quality change called better or
    worse only past two combined standard errors; a plant in one campaign only is named, and a
    folder without a summary is refused naming the file."""
    baseline_dips = [40.0, 41.5, 39.0, 42.0, 40.5, 41.0, 39.5, 40.0, 42.5, 41.0]
    learned_dips = [46.0, 43.0, 39.0, 38.5, 40.0, 38.0, 39.5, 38.5, 40.0, 39.0, 38.0, 39.5]
    hil = str(ROOT / "scripts/hil")
    summaries = {}
    for name, shift_nm, extra in (("ref", 0.0, []), ("new", -3.0, ["x_max_plus10"])):
        d = tmp_path / f"{name}_runs"
        (d / "runs").mkdir(parents=True)
        runs = [synthetic_run("baseline", baseline_dips)] + [
            synthetic_run("adaptive", [v + shift_nm + 0.3 * k for v in learned_dips]) for k in range(3)]
        for plant in extra:
            r = synthetic_run("adaptive", learned_dips)
            r["plant"] = f"plant_rt/config/offnominal/{plant}.toml"
            runs.append(r)
        for i, r in enumerate(runs):
            (d / "runs" / f"{i:04d}.json").write_text(json.dumps(r) + "\n")
        p = subprocess.run([hil, "campaign", "--report-from", str(d), "--out", str(tmp_path / name)],
                           cwd=ROOT, capture_output=True, text=True, timeout=60)
        assert p.returncode == 0, p.stderr
        summaries[name] = json.loads((tmp_path / name / "summary.json").read_text())
    p = subprocess.run([hil, "campaign", "--compare", str(tmp_path / "ref"), str(tmp_path / "new"),
                        "--out", str(tmp_path / "cmp")], cwd=ROOT, capture_output=True, text=True, timeout=60)
    print(p.stdout)
    assert p.returncode == 0, p.stderr
    text = (tmp_path / "cmp" / "compare.md").read_text()
    assert text in p.stdout
    row = next(line for line in text.splitlines() if line.startswith("| nominal |")).split(" | ")
    a = summaries["ref"]["plants"]["nominal"]["learned_minus_baseline"]["true_torque_dip_nm"]
    b = summaries["new"]["plants"]["nominal"]["learned_minus_baseline"]["true_torque_dip_nm"]
    se2 = 2 * (a["se"] ** 2 + b["se"] ** 2) ** 0.5
    assert abs(b["diff"] - a["diff"] + 3.0) < 1e-9 and 3.0 > se2  # the 3 N m is past the noise
    dip = row[7]
    assert dip.startswith(f"{a['diff']:+.1f} -> {b['diff']:+.1f} ({b['diff'] - a['diff']:+.1f} +- {se2:.1f})"), dip
    assert dip.endswith("(better)"), dip
    peak = row[8]  # the same 140 N m in both: no change, no verdict
    assert "(better)" not in peak and "(worse)" not in peak, peak
    assert row[1] == "3/3 -> 3/3" and row[2] == "3 -> 3", row
    assert "| x_max_plus10 | only in NEW |" in text
    # Reversed, the same change is a loss.
    p = subprocess.run([hil, "campaign", "--compare", str(tmp_path / "new"), str(tmp_path / "ref"),
                        "--out", str(tmp_path / "cmp2")], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and "| x_max_plus10 | only in REF |" in p.stdout, p.stderr
    assert next(line for line in p.stdout.splitlines() if line.startswith("| nominal |")).split(" | ")[7].endswith("(worse)")
    # A folder that is not a campaign's: refused, naming the file; nothing written.
    p = subprocess.run([hil, "campaign", "--compare", str(tmp_path / "ref"), str(tmp_path / "ref_runs"),
                        "--out", str(tmp_path / "cmp3")], cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and f"{tmp_path / 'ref_runs' / 'summary.json'}" in p.stderr, p.stderr
    assert not (tmp_path / "cmp3").exists()
    (tmp_path / "ref_runs" / "summary.json").write_text("{}")
    p = subprocess.run([hil, "campaign", "--compare", str(tmp_path / "ref"), str(tmp_path / "ref_runs")],
                       cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert p.returncode == 2 and "no 'plants' table (not a campaign summary)" in p.stderr, p.stderr
