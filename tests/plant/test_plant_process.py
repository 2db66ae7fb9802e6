"""plant_rt as a process: configuration errors, open loop with an LCM trace, lockstep
over the socketcand hub against a stand-in TCU (deterministic for a seed), and real time."""
import os
import pathlib
import re
import subprocess
import sys
import time

import lcm
import pytest

from clutch_hil import plant_timing_t, plant_truth_t

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from conftest import BUILD, SOURCE  # noqa: E402

PLANT = str(BUILD / "plant_rt" / "plant_rt")
TCU = str(BUILD / "plant_rt" / "profile_tcu")
BASELINE = str(SOURCE / "plant_rt" / "profiles" / "baseline.csv")


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize("text, message", [
    ("[onc]\nx_maxx = 1.0\n", "unknown key 'onc.x_maxx'"),
    ("[onc]\nx_max = \"2 kPa\"\n", "'kPa' is a pressure (Pa), but onc.x_max is a length (m)"),
    ("[driveline]\nvehicle_mass = -1500.0\n", "driveline.vehicle_mass must be a positive number"),
    ("[onc]\nx_free = \"2.5 mm\"\n", "onc.x_free (0.0025 m) must be less than onc.x_max"),
    ("[onc]\nk1_fill = \"3 mm\"\n", "onc.k1_fill takes no unit"),
    ("[sequence]\nrepetitions = 2.5\n", "sequence.repetitions must be an integer"),
    ("[nosuch]\nx = 1\n", "unknown key 'nosuch.x'"),
    ("[sequence]\noil_temperatures = [\"60 degC\", 200.0]\n", "sequence.oil_temperatures[1] must be in (-40, 160) degC"),
    ("[sequence]\noil_temperatures = [\"60 kPa\"]\n", "sequence.oil_temperatures is a temperature (degC)"),
    ("[sequence]\noil_temperatures = 60.0\n", "sequence.oil_temperatures must be an array"),
    ("[onc\nx = 1\n", "bad.toml:1"),
])
def test_bad_config_is_refused_naming_the_key(tmp_path, text, message):
    cfg = write(tmp_path, "bad.toml", text)
    r = subprocess.run([PLANT, "--config", cfg, "--print-config"], capture_output=True, text=True, timeout=30)
    assert r.returncode != 0
    assert message in r.stderr, r.stderr


def test_effective_config_round_trips(tmp_path):
    cfg = write(tmp_path, "c.toml", "[onc]\nx_max = \"2.2 mm\"\nk_iso = \"1.1 kN/m\"\n[oil]\ntemperature = \"20 degC\"\n"
                "[sequence]\noil_temperatures = [\"50 degC\", 80.0]\n")
    dump = subprocess.run([PLANT, "--config", cfg, "--print-config"], capture_output=True, text=True, check=True).stdout
    assert "x_max = 0.0022  # m" in dump and "k_iso = 1100.0  # N/m" in dump and "temperature = 20.0  # degC" in dump
    assert "oil_temperatures = [50, 80]  # degC" in dump
    again = write(tmp_path, "again.toml", dump)
    dump2 = subprocess.run([PLANT, "--config", again, "--print-config"], capture_output=True, text=True, check=True).stdout
    assert dump2 == dump


def read_truth(path):
    return [plant_truth_t.decode(e.data) for e in lcm.EventLog(str(path), "r") if e.channel == "PLANT_TRUTH"]


def test_open_loop_run_writes_truth_with_the_shift_events(tmp_path):
    cfg = write(tmp_path, "p.toml", "[sequence]\nrepetitions = 2\n")
    log = tmp_path / "ol.lcmlog"
    r = subprocess.run([PLANT, "--config", cfg, "--mode", "openloop", "--profile", BASELINE, "--lcm",
                        f"file://{log}?mode=w"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert len(re.findall(r"shift +\d+: t23 \+0\.\d+ s, t34 \+0\.\d+ s, lock-up \+0\.\d+ s", r.stderr)) == 2, r.stderr
    truth = read_truth(log)
    assert len(truth) > 2000
    regions = {t.onc_region for t in truth}
    assert regions == {1, 2, 3, 4}
    assert any(t.t23_us > 0 for t in truth) and any(t.t34_us > 0 for t in truth)
    assert max(t.onc_chamber_pa for t in truth) > 0.9e6
    assert {0, 1} <= {t.sequence_index for t in truth} <= {0, 1, 2}  # 2: the sequence is done


def lockstep_run(bus, tmp_path, tag, seed, extra=()):
    cfg = write(tmp_path, "ls.toml", "[sequence]\nrepetitions = 2\n")
    log = tmp_path / f"{tag}.lcmlog"
    plant = subprocess.Popen([PLANT, "--config", cfg, "--mode", "lockstep", "--can", bus, "--seed", str(seed),
                              "--lcm", f"file://{log}?mode=w", *extra], stderr=subprocess.PIPE, text=True)
    time.sleep(0.2)
    tcu = subprocess.run([TCU, "--can", bus, "--lockstep", "--profile", BASELINE, "--idle-timeout", "5"], capture_output=True,
                         text=True, timeout=120)
    _, err = plant.communicate(timeout=120)
    assert plant.returncode == 0, err
    assert tcu.returncode == 0, tcu.stderr
    return log, err, tcu.stdout


def strip_utime(msgs):
    out = []
    for m in msgs:
        m.utime = 0
        out.append(m.encode())
    return out


def test_lockstep_over_the_hub_is_deterministic_for_a_seed(hub, tmp_path):
    log_a, err_a, tcu_a = lockstep_run(hub, tmp_path, "a", 5)
    log_b, err_b, _ = lockstep_run(hub, tmp_path, "b", 5)
    assert "rejected 0" in tcu_a, tcu_a
    assert "commands accepted" in err_a and "rejected 0" in err_a, err_a
    a, b = (strip_utime(read_truth(p)) for p in (log_a, log_b))
    assert len(a) > 1500
    assert a == b  # same seed: the same trace, bit for bit (wall-clock utime aside)
    # The truth does not depend on the sensor-noise seed (noise never feeds back into the
    # physics in open loop), but the frames, and so a closed loop, do.


def test_realtime_run_reports_jitter_and_timing(hub, tmp_path):
    cfg = write(tmp_path, "rt.toml", "[sequence]\nrepetitions = 5\n")  # the duration ends the run
    log = tmp_path / "rt.lcmlog"
    plant = subprocess.Popen([PLANT, "--config", cfg, "--mode", "realtime", "--can", hub, "--duration", "1.5",
                              "--lcm", f"file://{log}?mode=w"], stderr=subprocess.PIPE, text=True)
    tcu = subprocess.Popen([TCU, "--can", hub, "--profile", BASELINE, "--idle-timeout", "2"], stdout=subprocess.PIPE,
                           text=True)
    _, err = plant.communicate(timeout=60)
    out, _ = tcu.communicate(timeout=60)
    assert plant.returncode == 0, err
    m = re.search(r"(\d+) ticks, (\d+) late; wake-up jitter p50 ([\d.]+) us p99 ([\d.]+) us", err)
    assert m, err
    assert int(m.group(1)) == 1500
    print(err)
    timing = [plant_timing_t.decode(e.data) for e in lcm.EventLog(str(log), "r") if e.channel == "PLANT_TIMING"]
    assert timing and timing[-1].mode == "realtime" and timing[-1].cvode_steps > 0
    assert sum(t.ticks for t in timing) == 1500
    assert 0.5 < timing[0].speed_vs_realtime < 1.5
