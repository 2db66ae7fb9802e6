#!/usr/bin/env python3
"""Benchmarks of the bench, printed in one run (figures, not pass/fail: these machines
are shared and noisy, so compare ratios within one run):

    scripts/bench [--realtime-seconds 60] [--shifts 10] [--no-vm] [--build-dir DIR]

- lockstep speed as a multiple of real time: in process (plant and controller in one
  thread over the memory bus, campaign_run) and over the bus (the real binaries over the
  socketcand hub);
- real-time wake-up jitter p50 / p99 / p99.9 and late ticks of plant_rt over at least
  60 s against the real controller, and the controller's compute time per tick;
- frame latency from send to receive: on the hub, and on vcan (on the host where its
  kernel has vcan, else inside the VM of scripts/vm-run, whose emulated CPU makes it a
  pessimistic figure).
"""
from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PLANT_CFG = ROOT / "plant_rt" / "config" / "offnominal" / "x_max_plus10.toml"


def sh(cmd, **kw):
    return subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, **kw)


class Hub:
    def __init__(self, build: Path):
        self.p = subprocess.Popen([str(build / "protocol/chil-proto"), "hub", "--port", "0"], stdout=subprocess.PIPE,
                                  text=True)
        port = int(re.search(r":(\d+)", self.p.stdout.readline()).group(1))
        self.url = f"socketcand://127.0.0.1:{port}/vcan0"

    def close(self):
        self.p.terminate()
        self.p.wait(timeout=10)


def plant_config(tmp: Path, shifts: int) -> Path:
    cfg = tmp / "plant.toml"
    cfg.write_text(PLANT_CFG.read_text() + f"\n[sequence]\nrepetitions = {shifts}\n")
    return cfg


def binaries(build: Path, bus: str, mode: str, cfg: Path, duration_s: float = 0):
    plant_cmd = [str(build / "plant_rt/plant_rt"), "--config", str(cfg), "--mode", mode, "--can", bus]
    if duration_s:
        plant_cmd += ["--duration", str(duration_s)]
    plant = subprocess.Popen(plant_cmd, stderr=subprocess.PIPE, text=True)
    time.sleep(0.3)
    ctl = sh([str(build / "controller/controller"), "--can", bus, "--idle-timeout", "5"]
             + (["--lockstep"] if mode == "lockstep" else []), timeout=3600)
    _, perr = plant.communicate(timeout=3600)
    if plant.returncode != 0 or ctl.returncode != 0:
        sys.exit(f"bench: the {mode} run failed:\n{perr[-2000:]}\n{ctl.stderr[-2000:]}")
    return perr, ctl.stderr


def grab(pattern, text, what):
    m = re.search(pattern, text)
    if not m:
        sys.exit(f"bench: no {what} in:\n{text[-2000:]}")
    return m


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--realtime-seconds", type=float, default=60.0)
    ap.add_argument("--shifts", type=int, default=10, help="shifts of the lockstep speed runs")
    ap.add_argument("--no-vm", action="store_true", help="skip the vcan latency when the host has no vcan")
    ap.add_argument("--build-dir", type=Path, default=ROOT / "build/default")
    a = ap.parse_args()
    if a.realtime_seconds <= 0 or a.shifts < 1:
        ap.error("--realtime-seconds and --shifts must be positive")
    build = a.build_dir.resolve()
    rows = []
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        # 1. In process.
        r = sh([str(build / "controller/campaign_run"), "--plant", str(PLANT_CFG), "--shifts", str(a.shifts)], timeout=3600)
        if r.returncode != 0:
            sys.exit(f"bench: campaign_run failed: {r.stderr}")
        d = json.loads(r.stdout)
        rows.append(("lockstep in process (plant + controller, one thread)", f"{d['sim_s'] / d['wall_s']:.1f}x real time",
                     f"{d['sim_s']:.1f} s simulated in {d['wall_s']:.2f} s"))
        # 2. Over the bus, and 3. real time, against the real controller on the hub.
        hub = Hub(build)
        try:
            perr, cerr = binaries(build, hub.url, "lockstep", plant_config(tmp, a.shifts))
            m = grab(r"([\d.]+) s simulated in ([\d.]+) s wall \(([\d.]+)x real time\)", perr, "lockstep speed")
            rows.append(("lockstep over the socketcand hub (plant_rt + controller)", f"{m.group(3)}x real time",
                         f"{m.group(1)} s simulated in {m.group(2)} s"))
            shifts_rt = int(a.realtime_seconds / 2.5) + 2
            perr, cerr = binaries(build, hub.url, "realtime", plant_config(tmp, shifts_rt), a.realtime_seconds)
            m = grab(r"(\d+) ticks, (\d+) late; wake-up jitter p50 ([\d.]+) us p99 ([\d.]+) us p99.9 ([\d.]+) us max ([\d.]+) us",
                     perr, "jitter figures")
            rows.append((f"real-time wake-up jitter over {a.realtime_seconds:.0f} s", f"p50 {m.group(3)} us",
                         f"p99 {m.group(4)} us, p99.9 {m.group(5)} us, max {m.group(6)} us"))
            rows.append(("real-time late ticks", f"{m.group(2)} of {m.group(1)}", "a tick is late past its 2 ms period"))
            c = grab(r"compute per tick p50 ([\d.]+) us, p99 ([\d.]+) us, p99.9 ([\d.]+) us, max ([\d.]+) us", cerr,
                     "controller compute figures")
            rows.append(("controller compute per tick (controller_step)", f"p50 {c.group(1)} us",
                         f"p99 {c.group(2)} us, p99.9 {c.group(3)} us, max {c.group(4)} us"))
            lat = sh([str(build / "protocol/chil-proto"), "latency", "--bus", hub.url, "--count", "5000"], timeout=600)
            m = grab(r"p50 ([\d.]+) us, p99 ([\d.]+) us, p99.9 ([\d.]+) us", lat.stdout, "hub latency")
            rows.append(("frame latency send -> receive, socketcand hub (TCP loopback)", f"p50 {m.group(1)} us",
                         f"p99 {m.group(2)} us, p99.9 {m.group(3)} us"))
        finally:
            hub.close()
        # 4. vcan.
        latency_cmd = [str(build / "protocol/chil-proto"), "latency", "--bus", "vcan0", "--count", "5000"]
        where = None
        if sh([str(ROOT / "scripts/can-host-vcan"), "vcan0"]).returncode == 0:
            lat, where = sh(latency_cmd, timeout=600), "host vcan0"
        elif not a.no_vm:
            lat, where = sh([str(ROOT / "scripts/vm-run")] + latency_cmd, timeout=900), "vcan0 in the VM (emulated CPU)"
        if where:
            m = grab(r"p50 ([\d.]+) us, p99 ([\d.]+) us, p99.9 ([\d.]+) us", lat.stdout, "vcan latency")
            rows.append((f"frame latency send -> receive, {where}", f"p50 {m.group(1)} us",
                         f"p99 {m.group(2)} us, p99.9 {m.group(3)} us"))
        else:
            rows.append(("frame latency on vcan", "skipped", "no vcan on this host and --no-vm"))
    width = max(len(r[0]) for r in rows)
    print(f"\n{'benchmark':<{width}}  {'figure':<24}  detail")
    for name, fig, detail in rows:
        print(f"{name:<{width}}  {fig:<24}  {detail}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
