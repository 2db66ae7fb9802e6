"""The real plant_rt and controller binaries over the socketcand hub on the host:

- lockstep determinism: two runs with the same seed give identical LCM traces (every
  estimator state and shift summary, all but the wall-clock stamps);
- a real-time run and a lockstep run of the same scenario agree on the shift figures
  within the tolerances below (real time differs only where an answer missed its 2 ms
  period, when the plant holds the previous command one tick longer).
"""
import pathlib
import re
import subprocess
import sys
import time

import lcm

from clutch_hil import estimator_state_t, shift_summary_t

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from conftest import BUILD, SOURCE  # noqa: E402

PLANT = str(BUILD / "plant_rt" / "plant_rt")
CTL = str(BUILD / "controller" / "controller")
OFFNOMINAL = SOURCE / "plant_rt" / "config" / "offnominal" / "x_max_plus10.toml"
SHIFTS = 3

# Real time against lockstep, per shift. The detected times (fill delay, e_t23, e_t34) are
# allowed most: a one-tick change of the command history moves them by up to their own
# scatter against the plant's truth (t23 p95 ~20 ms, t34 p95 ~30 ms). Under load (the CI's
# 2 cores running other tests) real time has more late ticks, and a held command moves the
# events more (measured there: shift time 36 ms, t23 63 ms); a sequencing or unit error
# moves them by hundreds of ms.
TOLERANCE = {"shift_time_s": 0.060, "fill_delay_s": 0.100, "e_t23_s": 0.100, "e_t34_s": 0.060,
             "torque_dip_nm": 25.0, "torque_peak_nm": 25.0, "turbine_flare_radps": 5.0}


def run(bus, tmp_path, mode, tag, seed=7):
    cfg = tmp_path / "plant.toml"
    cfg.write_text(OFFNOMINAL.read_text() + f"\n[sequence]\nrepetitions = {SHIFTS}\n")
    log = tmp_path / f"{tag}.lcmlog"
    plant = subprocess.Popen([PLANT, "--config", str(cfg), "--mode", mode, "--seed", str(seed), "--can", bus],
                             stderr=subprocess.PIPE, text=True)
    time.sleep(0.2)
    ctl = subprocess.run([CTL, "--can", bus, "--lcm", f"file://{log}?mode=w", "--idle-timeout", "10"]
                         + (["--lockstep"] if mode == "lockstep" else []), capture_output=True, text=True, timeout=300)
    _, perr = plant.communicate(timeout=300)
    print(ctl.stdout, ctl.stderr, perr)
    assert plant.returncode == 0, perr
    assert ctl.returncode == 0, ctl.stderr
    assert "rejected 0" in ctl.stderr
    events = list(lcm.EventLog(str(log), "r"))
    states = [estimator_state_t.decode(e.data) for e in events if e.channel == "ESTIMATOR_STATE"]
    sums = [shift_summary_t.decode(e.data) for e in events if e.channel == "SHIFT_SUMMARY"]
    assert len(sums) == SHIFTS
    return states, sums, perr


def starved(plant_stderr):
    """What the plant said of its schedule: the controller abandons a shift on inputs 20 ms
    stale, so a wake-up later than that is the host's, not the bench's."""
    m = re.search(r"(\d+) ticks, (\d+) late; wake-up jitter .*? max ([\d.]+) us", plant_stderr)
    if not m:
        return "the plant printed no schedule report"
    ticks, late, worst_us = int(m.group(1)), int(m.group(2)), float(m.group(3))
    verdict = "the host starved the plant" if worst_us > 20e3 else "the plant kept its period"
    return f"{verdict}: {late} of {ticks} ticks late, latest wake-up {worst_us / 1e3:.1f} ms"


def without_utime(msg):
    msg.utime = 0
    return msg.encode()


def test_lockstep_runs_with_one_seed_give_identical_traces(hub, tmp_path):
    s1, m1, _ = run(hub, tmp_path, "lockstep", "a")
    s2, m2, _ = run(hub, tmp_path, "lockstep", "b")
    assert len(s1) == len(s2) > 1000
    assert [without_utime(s) for s in s1] == [without_utime(s) for s in s2]
    assert [without_utime(s) for s in m1] == [without_utime(s) for s in m2]
    # A different seed is a different run (the noise is real).
    s3, _, _ = run(hub, tmp_path, "lockstep", "c", seed=8)
    assert [without_utime(s) for s in s3] != [without_utime(s) for s in s1]


def test_realtime_and_lockstep_agree_on_the_shift_figures(hub, tmp_path):
    _, lock, _ = run(hub, tmp_path, "lockstep", "lockstep")
    _, real, perr = run(hub, tmp_path, "realtime", "realtime")
    assert "mode realtime" in perr
    worst = {k: 0.0 for k in TOLERANCE}
    for a, b in zip(lock, real):
        assert not a.aborted, a.abort_reason
        assert not b.aborted, (b.abort_reason, starved(perr))
        for k in TOLERANCE:
            worst[k] = max(worst[k], abs(getattr(a, k) - getattr(b, k)))
    print("real time vs lockstep, worst difference per figure:",
          ", ".join(f"{k} {v:.4g}" for k, v in worst.items()))
    for k, tol in TOLERANCE.items():
        assert worst[k] <= tol, (k, worst[k], tol)
