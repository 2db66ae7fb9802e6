"""can-utils and cantools on a real vcan0 with our tools (label vcan; runs in the VM):
candump sees what chil-proto sends, chil-proto receives what cansend sends, canplayer
replays our frame logs and cantools decodes candump's."""
import json
import subprocess
import time


def test_canplayer_replays_our_log_and_we_decode_it(tmp_path, chil_proto):
    samples = subprocess.run([chil_proto, "samples", "--count", "5"], capture_output=True, text=True,
                             check=True).stdout.splitlines()
    frames = [json.loads(s)["frame"] for s in samples]
    log = tmp_path / "bus.log"
    log.write_text("".join(f"(1700000000.{i * 1000:06d}) vcan0 {f}\n" for i, f in enumerate(frames)))
    dump = subprocess.Popen([chil_proto, "dump", "--bus", "vcan0", "-n", str(len(frames)), "--timeout", "30"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert "listening" in dump.stderr.readline()
    subprocess.run(["canplayer", "-I", str(log)], check=True, timeout=30)
    out, err = dump.communicate(timeout=40)
    assert dump.returncode == 0, err
    assert [line.split()[-1] for line in out.splitlines()] == frames
    dec = subprocess.run([chil_proto, "decode", "-"], input=out, capture_output=True, text=True, check=True)
    assert all(json.loads(x)["status"] == "ok" for x in dec.stdout.splitlines())


def test_candump_output_decodes_in_cantools(dbc_path, chil_proto):
    samples = subprocess.run([chil_proto, "samples", "--count", "2"], capture_output=True, text=True,
                             check=True).stdout.splitlines()
    frames = [json.loads(s)["frame"] for s in samples]
    cd = subprocess.Popen(["candump", "-L", "-n", str(len(frames)), "vcan0"], stdout=subprocess.PIPE, text=True)
    time.sleep(0.5)
    subprocess.run([chil_proto, "send", "--bus", "vcan0", *frames], check=True, timeout=30)
    out, _ = cd.communicate(timeout=30)
    r = subprocess.run(["cantools", "decode", "--single-line", str(dbc_path)], input=out, capture_output=True,
                       text=True, check=True)
    assert r.stdout.count("TCM_Speeds(") == 2 and r.stdout.count("PLANT_Status(") == 2
