"""The real plant_rt and controller binaries on a real vcan0 (label vcan: in the VM where
the host kernel has no CAN), recorded with candump:

- several shifts from a far-off theta0, in lockstep and in real time: the controller
  learns (the errors shrink) and neither process rejects a frame. Real time runs only on
  a host whose own kernel has vcan: the VM emulates its CPU (TCG; KVM hangs on these
  machines) and cannot keep a 2 ms period (measured 2026-12-16 with both processes in it:
  40-54 % late ticks, wake-up jitter p99 150-360 ms, controller compute max 20-40 ms, every
  shift aborted on stale speeds). Real time on the host is also covered over the hub
  (tests/test_hil_hub.py);
- the candump log replayed with canplayer into a fresh controller in listen-only mode
  reproduces the live controller's estimator trace, state for state.
"""
import os
import pathlib
import re
import subprocess
import sys
import time

import lcm
import pytest

from clutch_hil import estimator_state_t, shift_summary_t

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
from conftest import BUILD, SOURCE  # noqa: E402

PLANT = str(BUILD / "plant_rt" / "plant_rt")
CTL = str(BUILD / "controller" / "controller")
OFFNOMINAL = SOURCE / "plant_rt" / "config" / "offnominal" / "x_max_plus10.toml"


def plant_config(tmp_path, shifts):
    cfg = tmp_path / "plant.toml"
    cfg.write_text(OFFNOMINAL.read_text() + f"\n[sequence]\nrepetitions = {shifts}\n")
    return cfg


def controller_config(tmp_path, k1_scale, k2_scale):
    cfg = tmp_path / "controller.toml"
    cfg.write_text(f"[model]\nk1_fill = {1.76e-10 * k1_scale}\nk2_fill = {1.01e-7 * k2_scale}\n")
    return cfg


def wait_until_on_the_bus(proc, timeout_s=60):
    """The controller says "controller: on <bus>" once its socket is bound (in the
    emulated VM a process start can take most of a second): frames sent before that are
    in candump's log but not in what the controller saw, and a replay would differ."""
    seen = ""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        if not line:
            break
        seen += line
        if line.startswith("controller: on "):
            return seen
    raise AssertionError(f"the controller never came onto the bus: {seen}")


def run_on_vcan(tmp_path, mode, shifts, ctl_cfg, tag):
    log = tmp_path / f"{tag}.candump"
    lcmlog = tmp_path / f"{tag}.lcmlog"
    with open(log, "w") as f:
        # -r: a deep receive queue, so candump writing to a slow (9p) disk loses nothing.
        dump = subprocess.Popen(["candump", "-r", "8388608", "-L", "vcan0"], stdout=f)
        # The controller is on the bus before the plant's first frame, as candump is.
        ctl_p = subprocess.Popen([CTL, "--config", str(ctl_cfg), "--can", "vcan0", "--lcm", f"file://{lcmlog}?mode=w",
                                  "--idle-timeout", "20"] + (["--lockstep"] if mode == "lockstep" else []),
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        first = wait_until_on_the_bus(ctl_p)
        time.sleep(0.5)  # candump too
        plant = subprocess.Popen([PLANT, "--config", str(plant_config(tmp_path, shifts)), "--mode", mode, "--can", "vcan0"],
                                 stderr=subprocess.PIPE, text=True)
        _, perr = plant.communicate(timeout=900)
        out, err = ctl_p.communicate(timeout=120)
        ctl = subprocess.CompletedProcess(ctl_p.args, ctl_p.returncode, out, first + err)
        time.sleep(0.3)
        dump.terminate()
        dump.wait(timeout=10)
    print(ctl.stdout, ctl.stderr, perr)
    assert plant.returncode == 0, perr
    assert ctl.returncode == 0, ctl.stderr
    return ctl, perr, log, lcmlog


def estimator_trace(lcmlog):
    return [estimator_state_t.decode(e.data) for e in lcm.EventLog(str(lcmlog), "r") if e.channel == "ESTIMATOR_STATE"]


def assert_learns_without_rejections(tmp_path, mode):
    ctl, perr, _, lcmlog = run_on_vcan(tmp_path, mode, 5, controller_config(tmp_path, 0.5, 2.0), mode)
    assert "rejected 0" in ctl.stderr and "rejected 0" in perr
    sums = [shift_summary_t.decode(e.data) for e in lcm.EventLog(str(lcmlog), "r") if e.channel == "SHIFT_SUMMARY"]
    assert len(sums) == 5 and not any(s.aborted for s in sums), ctl.stdout
    first = abs(sums[0].e_t23_s) + abs(sums[0].e_t34_s)
    last = min(abs(s.e_t23_s) + abs(s.e_t34_s) for s in sums[-2:])
    print(f"|e_t23| + |e_t34|: first shift {first * 1e3:.0f} ms, best of the last two {last * 1e3:.0f} ms")
    assert first > 0.040  # the far-off theta0 is visible
    assert last < 0.6 * first
    return perr


def test_lockstep_on_vcan_the_controller_learns(tmp_path):
    assert_learns_without_rejections(tmp_path, "lockstep")


@pytest.mark.skipif(os.environ.get("IN_CLUTCH_VM") == "1",
                    reason="the emulated VM cannot keep a 2 ms real-time period (see the module's docstring)")
def test_realtime_on_vcan_the_controller_learns(tmp_path):
    perr = assert_learns_without_rejections(tmp_path, "realtime")
    assert "mode realtime" in perr


def test_a_replay_with_canplayer_reproduces_the_estimator_trace(tmp_path):
    cfg = controller_config(tmp_path, 1.0, 1.0)
    ctl, perr, log, live = run_on_vcan(tmp_path, "lockstep", 2, cfg, "live")
    assert "rejected 0" in ctl.stderr and "rejected 0" in perr
    assert len(re.findall(r"^shift +\d+: ", ctl.stdout, re.M)) == 2, ctl.stdout
    # The recorded bus into a fresh controller that never transmits.
    replay_log = tmp_path / "replay.lcmlog"
    listener = subprocess.Popen([CTL, "--config", str(cfg), "--can", "vcan0", "--listen-only", "--lockstep", "--idle-timeout", "5",
                                 "--lcm", f"file://{replay_log}?mode=w"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                text=True)
    first = wait_until_on_the_bus(listener)
    player = subprocess.run(["canplayer", "-I", str(log)], capture_output=True, text=True, timeout=600)
    out, err = listener.communicate(timeout=120)
    err = first + err
    print(out, err)
    assert player.returncode == 0, player.stderr
    assert listener.returncode == 0, err
    assert "listen-only" in err and "rejected 0, dropped 0" in err
    a = {s.plant_time_us: s for s in estimator_trace(live)}
    b = {s.plant_time_us: s for s in estimator_trace(replay_log)}
    common = sorted(set(a) & set(b))
    assert len(common) > 0.99 * len(a), (len(common), len(a), len(b))
    differ = [t for t in common if (a[t].x_hat_m, a[t].p_hat_pa, a[t].region, a[t].onc_cmd_pa, a[t].shift_phase)
              != (b[t].x_hat_m, b[t].p_hat_pa, b[t].region, b[t].onc_cmd_pa, b[t].shift_phase)]
    print(f"replay: {len(common)} estimator states matched by plant time, {len(differ)} differ")
    assert not differ, [(t, a[t].x_hat_m, b[t].x_hat_m) for t in differ[:5]]
