"""The socketcand hub with python-can's socketcand client as a peer nobody here wrote,
and our C++ client (chil-proto) on the other side: frames both ways, garbage answered."""
import re
import socket
import subprocess
import sys
import time

import can
import pytest

sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1]))


@pytest.fixture()
def hub(chil_proto):
    p = subprocess.Popen([chil_proto, "hub", "--bind", "127.0.0.1", "--port", "0"], stdout=subprocess.PIPE, text=True)
    line = p.stdout.readline()
    m = re.search(r"listening on 127\.0\.0\.1:(\d+)", line)
    assert m, line
    yield int(m.group(1))
    p.terminate()
    out, _ = p.communicate(timeout=10)
    assert p.returncode == 0, out
    print(line + out)


def python_can_bus(port):
    bus = can.Bus(interface="socketcand", channel="vcan0", host="127.0.0.1", port=port)
    time.sleep(0.1)  # past the hub's hold-off for a fresh raw-mode client
    return bus


def start_dump(chil_proto, port, n):
    p = subprocess.Popen([chil_proto, "dump", "--bus", f"socketcand://127.0.0.1:{port}/vcan0", "-n", str(n),
                          "--timeout", "20"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert "listening" in p.stderr.readline()
    time.sleep(0.1)
    return p


def test_python_can_to_cpp_client(hub, chil_proto):
    dump = start_dump(chil_proto, hub, 3)
    with python_can_bus(hub) as bus:
        bus.send(can.Message(arbitration_id=0x110, data=bytes([1, 2, 3, 4, 5, 6, 7, 8]), is_extended_id=False))
        bus.send(can.Message(arbitration_id=0x0A0, data=b"\x00\x0f", is_extended_id=False))
        bus.send(can.Message(arbitration_id=0x18DAF110, data=b"\xab", is_extended_id=True))
        out, err = dump.communicate(timeout=30)
    assert dump.returncode == 0, err
    frames = [line.split()[-1] for line in out.splitlines()]
    assert frames == ["110#0102030405060708", "0A0#000F", "18DAF110#AB"]
    assert all(line.split()[1] == "vcan0" for line in out.splitlines())


def test_cpp_client_to_python_can(hub, chil_proto):
    with python_can_bus(hub) as bus:
        subprocess.run([chil_proto, "send", "--bus", f"socketcand://127.0.0.1:{hub}/vcan0", "--gap-ms", "5",
                        "090#1122334455667788", "3A0#00"], check=True, timeout=20)
        got = []
        deadline = time.time() + 10
        while len(got) < 2 and time.time() < deadline:
            m = bus.recv(timeout=1.0)
            if m is not None:
                got.append(m)
    assert [(m.arbitration_id, bytes(m.data)) for m in got] == [(0x090, bytes.fromhex("1122334455667788")),
                                                                 (0x3A0, b"\x00")]


def test_garbage_gets_an_error_not_a_crash(hub):
    s = socket.create_connection(("127.0.0.1", hub), timeout=5)
    assert s.recv(64) == b"< hi >"
    s.sendall(b"\x00\xff GET / HTTP/1.1\r\n\r\n< open vcan0 >< send 123 2 11 >< send ZZZ 1 00 >")
    reply = b""
    deadline = time.time() + 5
    while reply.count(b"< error") < 3 and time.time() < deadline:
        reply += s.recv(4096)
    text = reply.decode()
    assert "< ok >" in text
    assert "< error garbage" in text
    assert "DLC 2 but 1 data bytes" in text
    assert "bad CAN ID 'ZZZ'" in text
    s.sendall(b"Z" * 100000)  # a flood: that connection is dropped, the hub goes on
    s.close()
    with python_can_bus(hub) as a, python_can_bus(hub) as b:
        a.send(can.Message(arbitration_id=0x123, data=b"\x01", is_extended_id=False))
        m = b.recv(timeout=5)
        assert m is not None and m.arbitration_id == 0x123
