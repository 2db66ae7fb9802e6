"""scripts/bench runs end to end on short settings and prints every figure it promises
(the figures themselves are not judged here: benchmarks print, they do not pass or fail)."""
import os
import pathlib
import subprocess

ROOT = pathlib.Path(__file__).resolve().parent.parent
BUILD = pathlib.Path(os.environ.get("CHIL_BUILD_DIR", ROOT / "build/default"))


def test_bench_prints_every_figure():
    r = subprocess.run([str(ROOT / "scripts/bench"), "--realtime-seconds", "3", "--shifts", "1", "--no-vm",
                        "--build-dir", str(BUILD)], cwd=ROOT, capture_output=True, text=True, timeout=600)
    print(r.stdout, r.stderr[-2000:])
    assert r.returncode == 0
    for row in ["lockstep in process", "lockstep over the socketcand hub", "real-time wake-up jitter over 3 s",
                "real-time late ticks", "controller compute per tick", "frame latency send -> receive, socketcand hub"]:
        assert row in r.stdout, row
    # The vcan row: measured on a host vcan0, or said to be skipped (--no-vm, no host vcan).
    assert any("vcan" in line and ("p50" in line or "skipped" in line) for line in r.stdout.splitlines())
    assert "x real time" in r.stdout and "p99.9" in r.stdout


def test_bench_refuses_bad_options():
    r = subprocess.run([str(ROOT / "scripts/bench"), "--realtime-seconds", "-1", "--build-dir", str(BUILD)], cwd=ROOT,
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--realtime-seconds" in r.stderr
