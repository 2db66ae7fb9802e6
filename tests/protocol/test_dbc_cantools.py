"""The DBC against cantools, the reference decoder users will use, and the C++ codec
against both cantools and the reference E2E implementation (PyPI autosar-e2e)."""
import json
import random
import re
import subprocess
import sys

import cantools
import e2e.p01
import pytest

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1]))
from conftest import run  # noqa: E402


@pytest.fixture(scope="module")
def db(dbc_path):
    return cantools.database.load_file(str(dbc_path), strict=True)


def data_id(msg):
    return msg.dbc.attributes["E2E_DataID"].value


def test_every_frame_has_e2e_period_and_timeout(db):
    assert len(db.messages) == 6
    for m in db.messages:
        names = [s.name for s in m.signals]
        assert names[:2] == ["E2E_CRC", "E2E_Counter"], m.name
        assert m.cycle_time and m.cycle_time > 0, m.name
        assert m.dbc.attributes["RxTimeoutMs"].value > m.cycle_time, m.name
        assert m.senders, m.name
    assert len({data_id(m) for m in db.messages}) == len(db.messages)


def test_cpp_encoded_frames_decode_in_cantools_and_pass_the_reference_e2e_check(db, chil_proto):
    out = run([chil_proto, "samples", "--count", "40", "--seed", "11"]).stdout.splitlines()
    assert len(out) == 40 * len(db.messages)
    for line in out:
        j = json.loads(line)
        assert j["decode"] == "ok"
        fid, hexdata = j["frame"].split("#")
        m = db.get_message_by_frame_id(int(fid, 16))
        data = bytes.fromhex(hexdata)
        assert e2e.p01.e2e_p01_check(bytearray(data), data_id(m)), j
        dec = m.decode(data, decode_choices=False, scaling=True)
        assert dec["E2E_Counter"] == j["counter"]
        for name, value in j["signals"].items():
            assert dec[name] == pytest.approx(value, abs=1e-9, rel=1e-12), (m.name, name)


def test_cantools_encoded_frames_decode_in_cpp(db, chil_proto):
    rng = random.Random(5)
    lines, expected = [], []
    for k in range(30):
        for m in db.messages:
            values = {}
            for s in m.signals[2:]:
                raw_lo = round((s.minimum - s.offset) / s.scale)
                raw_hi = round((s.maximum - s.offset) / s.scale)
                values[s.name] = rng.randint(raw_lo, raw_hi) * s.scale + s.offset
            values["E2E_CRC"] = 0
            values["E2E_Counter"] = k % 15
            data = bytearray(m.encode(values, scaling=True, strict=True))
            e2e.p01.e2e_p01_protect(data, data_id(m), increment_counter=False)
            lines.append(f"(1700000000.{k:06d}) vcan0 {m.frame_id:03X}#{data.hex().upper()}")
            expected.append((m.name, values))
    r = run([chil_proto, "decode", "-"], input="\n".join(lines) + "\n")
    got = [json.loads(x) for x in r.stdout.splitlines()]
    assert len(got) == len(expected)
    for g, (name, values) in zip(got, expected):
        assert g["status"] == "ok" and g["message"] == name, g
        assert g["counter"] == values["E2E_Counter"]
        for s, v in g["signals"].items():
            assert v == pytest.approx(values[s], abs=1e-9), (name, s)


def test_cpp_decoder_names_corrupt_frames(db, chil_proto):
    m = db.get_message_by_name("TCM_Speeds")
    data = bytearray(m.encode({"E2E_CRC": 0, "E2E_Counter": 3, "TurbineSpeedValid": 1, "OutputSpeedValid": 1,
                               "WheelSpeedValid": 1, "TurbineSpeed": 2000, "OutputSpeed": 800, "WheelSpeed": 300}))
    e2e.p01.e2e_p01_protect(data, data_id(m), increment_counter=False)
    bad = bytearray(data)
    bad[3] ^= 0x01
    lines = [f"(1.000000) vcan0 110#{data.hex()}", f"(1.000000) vcan0 110#{bad.hex()}",
             f"(1.000000) vcan0 110#{data[:6].hex()}", "this is not a log line"]
    r = subprocess.run([chil_proto, "decode", "-"], input="\n".join(lines) + "\n", capture_output=True, text=True)
    assert r.returncode == 1  # one unparseable line
    st = [json.loads(x)["status"] for x in r.stdout.splitlines()]
    assert st == ["ok", "bad_crc", "wrong_dlc"]
    assert "line 4" in r.stderr


def test_cantools_decode_cli_reads_our_frame_logs(dbc_path, chil_proto):
    out = run([chil_proto, "samples", "--count", "3", "--seed", "2"]).stdout.splitlines()
    log = []
    for i, line in enumerate(out):
        j = json.loads(line)
        log.append(f"(1700000000.{i:06d}) vcan0 {j['frame']}")
    r = run(["cantools", "decode", "--single-line", str(dbc_path)], input="\n".join(log) + "\n")
    assert r.stdout.count("TCU_VfsCmd(") == 3
    assert r.stdout.count("TCM_TorqueObs(") == 3
    assert "OncPressureCmd:" in r.stdout


def test_bus_load_is_under_half_at_500k(chil_proto):
    r = run([chil_proto, "busload"])
    print(r.stdout)
    m = re.search(r"at 500000 bit/s: ([0-9.]+) %", r.stdout)
    assert m, r.stdout
    assert float(m.group(1)) < 50.0
