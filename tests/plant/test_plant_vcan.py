"""plant_rt on a real vcan0 (label vcan; in the VM where the host has no CAN): a lockstep
run against the stand-in TCU, with candump recording the bus; every frame of the log
decodes with the DBC and passes the E2E checks, and the sequence completes."""
import json
import pathlib
import subprocess
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from conftest import BUILD, SOURCE  # noqa: E402

PLANT = str(BUILD / "plant_rt" / "plant_rt")
TCU = str(BUILD / "plant_rt" / "profile_tcu")
PROTO = str(BUILD / "protocol" / "chil-proto")
BASELINE = str(SOURCE / "plant_rt" / "profiles" / "baseline.csv")


def test_lockstep_on_vcan_with_candump_log(tmp_path):
    cfg = tmp_path / "p.toml"
    cfg.write_text("[sequence]\nrepetitions = 1\n")
    log = tmp_path / "bus.log"
    with open(log, "w") as f:
        # -r: a deep receive queue; in the VM (emulated CPU, log on 9p) candump with the
        # default one dropped a frame now and then (CI: 701 speeds against 700 observers).
        dump = subprocess.Popen(["candump", "-r", "8388608", "-L", "vcan0"], stdout=f)
        time.sleep(0.5)
        plant = subprocess.Popen([PLANT, "--config", str(cfg), "--mode", "lockstep", "--can", "vcan0"],
                                 stderr=subprocess.PIPE, text=True)
        tcu = subprocess.run([TCU, "--can", "vcan0", "--lockstep", "--profile", BASELINE, "--idle-timeout", "10"],
                             capture_output=True, text=True, timeout=300)
        _, err = plant.communicate(timeout=300)
        time.sleep(0.3)
        dump.terminate()
        dump.wait(timeout=10)
    assert plant.returncode == 0, err
    assert "rejected 0" in err and "shift   0:" in err, err
    assert "rejected 0" in tcu.stdout, tcu.stdout
    dec = subprocess.run([PROTO, "decode", str(log)], capture_output=True, text=True, timeout=120)
    assert dec.returncode == 0, dec.stderr
    rows = [json.loads(x) for x in dec.stdout.splitlines()]
    by_msg = {}
    for r in rows:
        assert r["status"] == "ok", r
        by_msg[r["message"]] = by_msg.get(r["message"], 0) + 1
    # Every 2 ms period has speeds, the observer and the answering command. Until the
    # controller is up (and after a frame lost) the plant repeats a period's frames every
    # 200 ms (plant_rt/src/process.cpp), so a slow start in the VM sends the first period
    # twice (CI: 701 speeds and observers against 700 commands). Periods are therefore
    # counted by the plant time the observer carries and the command echoes (20 bits of
    # 0.01 ms).
    obs_ms = {round(r["signals"]["PlantSimTime"], 2) for r in rows if r["message"] == "TCM_TorqueObs"}
    echo_ms = {round(r["signals"]["PlantTimeEcho"], 2) for r in rows if r["message"] == "TCU_VfsCmd"}
    obs_wrapped = {round(t % 10485.76, 2) for t in obs_ms}
    assert len(obs_ms) > 500, len(obs_ms)
    assert obs_wrapped == echo_ms, sorted(obs_wrapped ^ echo_ms)[:10]  # every period answered
    assert by_msg["TCM_Speeds"] == by_msg["TCM_TorqueObs"], by_msg  # sent, and repeated, together
    assert by_msg["ECM_Engine"] > 100 and by_msg["PLANT_Status"] > 50
