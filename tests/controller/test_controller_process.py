"""The controller binary against the plant_rt binary over the socketcand hub, in lockstep:
shifts complete with no frame rejected, the learned state is saved and loaded on the next
run, a corrupt learned-state file is refused and kept aside, bad configs are refused."""
import json
import pathlib
import re
import subprocess
import sys
import time

import lcm
import pytest

from clutch_hil import adaptation_record_t, estimator_state_t, shift_summary_t

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from conftest import BUILD  # noqa: E402

PLANT = str(BUILD / "plant_rt" / "plant_rt")
CTL = str(BUILD / "controller" / "controller")


def hil_run(bus, tmp_path, store, shifts=2, tag="a", ctl_args=()):
    cfg = tmp_path / "plant.toml"
    cfg.write_text(f"[sequence]\nrepetitions = {shifts}\n")
    log = tmp_path / f"{tag}.lcmlog"
    plant = subprocess.Popen([PLANT, "--config", str(cfg), "--mode", "lockstep", "--can", bus], stderr=subprocess.PIPE,
                             text=True)
    time.sleep(0.2)
    ctl = subprocess.run([CTL, "--can", bus, "--lockstep", "--store", str(store), "--lcm", f"file://{log}?mode=w",
                          "--idle-timeout", "10", *ctl_args], capture_output=True, text=True, timeout=300)
    _, perr = plant.communicate(timeout=300)
    assert plant.returncode == 0, perr
    assert ctl.returncode == 0, ctl.stderr
    return ctl, perr, log


def test_hil_lockstep_over_the_hub_and_the_learned_state_persists(hub, tmp_path):
    store = tmp_path / "learned.json"
    ctl, perr, log = hil_run(hub, tmp_path, store)
    print(ctl.stdout, ctl.stderr)
    assert "no learned state" in ctl.stderr
    assert len(re.findall(r"^shift +\d+: ok", ctl.stdout, re.M)) == 2, ctl.stdout
    assert "rejected 0" in ctl.stderr and "commands accepted" in perr and "rejected 0" in perr
    events = list(lcm.EventLog(str(log), "r"))
    sums = [shift_summary_t.decode(e.data) for e in events if e.channel == "SHIFT_SUMMARY"]
    states = [estimator_state_t.decode(e.data) for e in events if e.channel == "ESTIMATOR_STATE"]
    assert len(sums) == 2 and not any(s.aborted for s in sums)
    assert {s.region for s in states} >= {1, 2, 3, 4}
    adapts = [adaptation_record_t.decode(e.data) for e in events if e.channel == "ADAPTATION"]
    for a in adapts:  # theta0 stays inside its physical bounds (0.25..4 of calibration)
        assert a.method == "kalman" and all(v > 0 for v in a.theta_after)
    assert store.exists()
    saved = json.loads(store.read_text())
    assert saved["version"] == 3 and len(saved["state"]["adapter"]["window"]) == 2
    # The Region-3 drive's table: one cell, in the plant's 80 degC oil.
    cells = saved["state"]["region3_drive_cells"]
    assert len(cells) == 1 and cells[0]["oil_c"] == 80 and isinstance(cells[0]["trusted"], bool), cells
    # The next run starts from what the first learned, the adapter's memory with it.
    ctl2, _, _ = hil_run(hub, tmp_path, store, shifts=1, tag="b")
    assert re.search(r"learned state v2 from 2 shifts loaded .*; adapter memory restored \(2 shifts in its window, "
                     r"2 updates\); the Region-3 drive by oil: 80 degC (trusted|not trusted), margin ", ctl2.stderr), ctl2.stderr
    assert len(json.loads(store.read_text())["state"]["adapter"]["window"]) == 3


def test_a_corrupt_learned_state_is_refused_and_kept_aside(hub, tmp_path):
    store = tmp_path / "learned.json"
    store.write_text('{"schema": "clutch-hil/learned-state", "version": 1, "crc32": "00000000", "state": {}}')
    ctl, _, _ = hil_run(hub, tmp_path, store, shifts=1)
    assert "fails its CRC-32 check" in ctl.stderr
    aside = tmp_path / "learned.json.refused-1"
    assert aside.exists() and "00000000" in aside.read_text()
    fresh = json.loads(store.read_text())  # a fresh file in its place ("00000000" may be in its numbers)
    assert fresh["schema"] == "clutch-hil/learned-state" and fresh["crc32"] != "00000000"


def test_a_failing_store_is_reported_and_flagged_and_the_controller_goes_on(hub, tmp_path):
    store = tmp_path / "no-such-dir" / "learned.json"
    ctl, _, log = hil_run(hub, tmp_path, store, shifts=2)
    assert len(re.findall(r"^shift +\d+: ok", ctl.stdout, re.M)) == 2, ctl.stdout
    assert "cannot write learned state" in ctl.stderr and "saved again after the next shift" in ctl.stderr, ctl.stderr
    assert "learned state saved 0 times" in ctl.stderr
    flags = [estimator_state_t.decode(e.data).fault_flags for e in lcm.EventLog(str(log), "r")
             if e.channel == "ESTIMATOR_STATE"]
    assert any(f & (1 << 8) for f in flags)  # TCU fault: store write failed (sticky)
    assert not store.parent.exists()


def adaptation_methods(log):
    return [adaptation_record_t.decode(e.data).method for e in lcm.EventLog(str(log), "r") if e.channel == "ADAPTATION"]


def test_the_adapter_is_configured_by_its_section_and_a_flag_wins(hub, tmp_path):
    cfg = tmp_path / "ctl.toml"
    cfg.write_text('[adapter]\njacobian = "rls"\nwindow_shifts = 4\nk_prior = "0 ms"\n')
    _, _, log = hil_run(hub, tmp_path, tmp_path / "s1.json", shifts=1, tag="rls", ctl_args=("--config", str(cfg)))
    methods = adaptation_methods(log)
    assert methods and set(methods) == {"rls"}, methods
    _, _, log = hil_run(hub, tmp_path, tmp_path / "s2.json", shifts=1, tag="lms",
                        ctl_args=("--config", str(cfg), "--jacobian", "lms"))
    methods = adaptation_methods(log)
    assert methods and set(methods) == {"lms"}, methods


def test_controller_config_takes_units(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text('[shaper]\nbaseline_stroke_pressure = "20.3 psi"\nbaseline_boost = "100 ms"\nbaseline_fill = "0 ms"\n'
                   'boost_end_x_fraction = "5 %"\n'
                   '[model]\nx_free = "0.6 mm"\nk1_fill = "1.76e-10 m3/(s*Pa)"\n'
                   '[detector]\nlag = "-11 ms"\nonset_lag = "-2 ms"\nonset_threshold = 5\ndriveline_observer = true\n'
                   't34_from_breakaway = false\nbreakaway_look_past = false\n')
    # the lags are calibrated offsets: they may be leads
    r = subprocess.run([CTL, "--config", str(cfg), "--can", "socketcand://127.0.0.1:1/vcan0"], capture_output=True,
                       text=True, timeout=30)
    # Past the config: it fails only on the (absent) bus.
    assert r.returncode == 1 and "socketcand" in r.stderr and str(cfg) not in r.stderr, r.stderr


@pytest.mark.parametrize("text, message", [
    ("[model]\nk1_fil = 1e-10\n", "unknown key 'model.k1_fil'"),
    ("[model]\nx_free = 0.003\n", "model.x_free must be less than model.x_max"),
    ("[model]\nk1_fill = \"fast\"\n", 'model.k1_fill = "fast" does not start with a number'),
    ("[shaper]\nbaseline_boost = \"20 psi\"\n",
     "'psi' is a pressure (Pa), but shaper.baseline_boost is a time (s)"),
    ("[shaper]\nbaseline_fill = \"90 ms\"\n",
     "shaper.baseline_fill must be 0 (the detected t23 ends the fill) or at least shaper.baseline_boost"),
    ("[model]\nf0 = \"-5 N\"\n", "model.f0 must be a non-negative finite value"),
    ("[loops]\ntorque_phase = \"150 parsecs\"\n", "unknown unit 'parsecs' (expected a time (s))"),
    ("[loops]\ntorque_phase = \"0 ms\"\n", "loops.torque_phase must be positive"),
    ("[loops]\ntorque_law_min = \"-5 ms\"\n", "loops.torque_law_min must be a non-negative finite value"),
    ("[model]\narea = true\n", "model.area must be a number (SI) or a \"value unit\" string"),
    ("[shaper]\nboost_end_x_fraction = \"120 %\"\n", "shaper.boost_end_x_fraction must be a fraction from 0 to 1"),
    ("[shaper]\nboost_end_x_fraction = \"5 ms\"\n", "'ms' is a time (s), but shaper.boost_end_x_fraction is a fraction"),
    ("[detector]\n\ndriveline_observer = 1\n", "c.toml:3: detector.driveline_observer must be true or false"),
    ("[loops]\nofg_margin = 0.95\n", "loops.ofg_margin must be at least 1"),
    ("[loops]\nregion3_drive = \"5 ms\"\n", "'ms' is a time (s), but loops.region3_drive is a pressure (Pa)"),
    ("[shaper]\nboost_max = \"20 psi\"\n", "'psi' is a pressure (Pa), but shaper.boost_max is a time (s)"),
    ("[shaper]\nstroke_max = \"-25 ms\"\n", "shaper.stroke_max must be a non-negative finite value"),
    ("[shaper]\nboost_cap_crawl = \"20 kPa\"\n", "'kPa' is a pressure (Pa), but shaper.boost_cap_crawl is a time (s)"),
    ("[loops]\nofg_floor = \"5 psi\"\n", "'psi' is a pressure (Pa), but loops.ofg_floor is a torque"),
    ("[detector]\nonset_shape_ramp = \"0 ms\"\n", "detector.onset_shape_ramp must be positive while detector.onset_shape_tc is"),
    ("[adapter]\njacobian = \"newton\"\n", 'adapter.jacobian must be "kalman", "rls" or "lms"'),
    ("[adapter]\nwindow_shifts = 0\n", "adapter.window_shifts must be a whole number of shifts from 1 to 100"),
    ("[adapter]\nevery_n_shifts = 2.5\n", "adapter.every_n_shifts must be a whole number of shifts from 1 to 100"),
    ("[loops]\nregion3_drive_confirm = 0\n", "loops.region3_drive_confirm must be a whole number of shifts from 1 to 100"),
    ("[adapter]\nk_prior = \"5 psi\"\n", "'psi' is a pressure (Pa), but adapter.k_prior is a time (s)"),
    ("[adapter]\nmax_step = 0\n", "adapter.max_step must be positive"),
    ("[adapter]\nfd_step = 0\n", "adapter.fd_step must be above 0 and at most 0.4"),
    ("[adapter]\nfd_step = 0.5\n", "adapter.fd_step must be above 0 and at most 0.4"),
    ("[adapter]\nk_prior_residual = \"1 kPa\"\n", "'kPa' is a pressure (Pa), but adapter.k_prior_residual is a time (s)"),
    ("[adapter]\nidentify_f0 = \"yes\"\n", "adapter.identify_f0 must be true or false"),
    ("[adapter]\nadapt_stroke = 1\n", "adapter.adapt_stroke must be true or false"),
    ("[model]\nlaminar_visc_exponent = 3\n", "model.laminar_visc_exponent must be from 0 to 2"),
    ("[loops]\ntorque_pi_waits_for_contact = true\n", 'loops.torque_pi_waits_for_contact must be "never", "after_approach" or "always"'),
    ("[loops]\ntorque_pi_waits_for_contact = \"sometimes\"\n", "loops.torque_pi_waits_for_contact must be"),
    ("[shaper]\nboost_cap_from_approach = \"on\"\n", "shaper.boost_cap_from_approach must be true or false"),
    ("[shaper]\ncap_follows_temperature = 1\n", "shaper.cap_follows_temperature must be true or false"),
    ("[loops]\nregion3_drive_oil_band = \"5 ms\"\n", "'ms' is a time (s), but loops.region3_drive_oil_band is a temperature"),
    ("[loops]\nregion3_drive_cell = \"5 kPa\"\n", "'kPa' is a pressure (Pa), but loops.region3_drive_cell is a temperature"),
    ("[loops]\nregion3_drive_after_release = \"50 degC\"\n",
     "'degC' is a temperature (degC), but loops.region3_drive_after_release is a time"),
    ("[loops]\nregion3_drive_after_release = \"-50 ms\"\n", "loops.region3_drive_after_release must be a non-negative"),
    ("[loops]\nspeed_change = \"250 kPa\"\n", "'kPa' is a pressure (Pa), but loops.speed_change is a time"),
    ("[loops]\nspeed_change = \"-250 ms\"\n", "loops.speed_change must be a non-negative"),
    ("[loops]\nspeed_change_reaim = \"yes\"\n", "loops.speed_change_reaim must be true or false"),
    ("[loops]\nspeed_change_ff = \"live\"\n", 'loops.speed_change_ff must be "frozen" or "converter"'),
    ("[loops]\nspeed_change_ff = 1\n", 'loops.speed_change_ff must be "frozen" or "converter"'),
    ("[loops]\nspeed_change_plan = \"290 kPa\"\n", "'kPa' is a pressure (Pa), but loops.speed_change_plan is a time"),
    ("[loops]\nspeed_change_plan_from_reaim = \"yes\"\n", "loops.speed_change_plan_from_reaim must be true or false"),
    ("[loops]\nregion3_drive_below_ceiling = \"100 ms\"\n",
     "'ms' is a time (s), but loops.region3_drive_below_ceiling is a pressure"),
    ("[loops]\nofg_overpower_margin = \"70 kPa\"\n",
     "'kPa' is a pressure (Pa), but loops.ofg_overpower_margin is a torque"),
    ("[loops]\nofg_overpower_margin = \"-70 Nm\"\n", "loops.ofg_overpower_margin must be a non-negative"),
    ("[loops]\nto_plates_on_model_t34 = 1\n", "loops.to_plates_on_model_t34 must be true or false"),
    ("[loops]\nto_plates_model_lead = \"-5 ms\"\n", "loops.to_plates_model_lead must be a non-negative"),
    ("[loops]\nto_plates_read_fall = \"-10 Nm\"\n", "loops.to_plates_read_fall must be a non-negative"),
    ("[loops]\nto_plates_model_lead = \"5 kPa\"\n",
     "'kPa' is a pressure (Pa), but loops.to_plates_model_lead is a time"),
    ("[loops]\nregion3_drive_below_ceiling_margin = \"10 kPa\"\n",
     "'kPa' is a pressure (Pa), but loops.region3_drive_below_ceiling_margin is a torque"),
    ("[loops]\nratio_integral_leak = \"-30 ms\"\n", "loops.ratio_integral_leak must be a non-negative"),
    ("[loops]\nspeed_change_slip = \"5 ms\"\n", "'ms' is a time (s), but loops.speed_change_slip is an angular speed"),
    ("[loops]\nspeed_change_slip = 0\n", "loops.speed_change_slip must be positive"),
    ("[loops]\ntorque_phase_to_plates = \"15 kPa\"\n",
     "'kPa' is a pressure (Pa), but loops.torque_phase_to_plates is a torque"),
    ("[loops]\ntorque_phase_to_plates = -15\n", "loops.torque_phase_to_plates must be a non-negative"),
    ("[loops]\nlive_turbine_torque_tau = \"20 kPa\"\n", "loops.live_turbine_torque_tau is a time"),
    ("[loops]\nofg_overpower = -2\n", "loops.ofg_overpower must be a non-negative"),
    ("[detector]\ntorque_phase_lag = \"5 kPa\"\n", "detector.torque_phase_lag is a time"),
    ("[detector]\nbreakaway_steep = -500\n", "detector.breakaway_steep must be a non-negative"),
    ("[detector]\nbreakaway_steep = \"500 ms\"\n", "detector.breakaway_steep"),
    ("[detector]\nbreakaway_look_past = \"yes\"\n", "detector.breakaway_look_past must be true or false"),
    ("[adapter]\ntemperature_group = -5.0\n", "adapter.temperature_group must be a non-negative finite value"),
    ("[adapter]\ntemperature_group = \"5 kPa\"\n", "adapter.temperature_group"),
])
def test_bad_controller_config_is_refused(tmp_path, text, message):
    cfg = tmp_path / "c.toml"
    cfg.write_text(text)
    r = subprocess.run([CTL, "--config", str(cfg), "--can", "socketcand://127.0.0.1:1/vcan0"], capture_output=True,
                       text=True, timeout=30)
    assert r.returncode == 1
    assert message in r.stderr, r.stderr


def test_missing_bus_is_named():
    r = subprocess.run([CTL, "--can", "nosuchcan5"], capture_output=True, text=True, timeout=30)
    assert r.returncode == 1
    assert "nosuchcan5" in r.stderr or "no CAN support" in r.stderr, r.stderr


@pytest.mark.parametrize("args, name", [(["--adapt-window", "0"], "--adapt-window"),
                                        (["--adapt-window", "many"], "--adapt-window"),
                                        (["--k-prior", "-0.01"], "--k-prior")])
def test_bad_adapter_options_are_refused_by_name(args, name):
    r = subprocess.run([CTL, "--can", "vcan0", *args], capture_output=True, text=True, timeout=30)
    assert r.returncode != 0
    assert name in r.stderr, r.stderr
