"""LCM traces end to end: the C++ types published over udpm inside a private network
namespace, logged by the real lcm-logger, read back with Python lcm.EventLog and the
lcm-gen Python types."""
import os
import shutil
import subprocess

import lcm
import pytest

from clutch_hil import adaptation_record_t, estimator_state_t, plant_truth_t, shift_summary_t

URL = "udpm://239.255.76.67:7667?ttl=0"


def test_lcm_logger_log_reads_back_in_python(tmp_path, chil_proto):
    # Debian's lcm-logger (liblcm-bin), not the venv's: PyPI lcm installs a Python wrapper
    # of that name that leaves its child running when it is killed.
    logger = "/usr/bin/lcm-logger" if os.path.exists("/usr/bin/lcm-logger") else shutil.which("lcm-logger")
    if shutil.which("unshare") is None or logger is None:
        pytest.fail("unshare and lcm-logger are needed (scripts/setup installs them)")
    log = tmp_path / "trace.lcmlog"
    # Multicast stays inside this namespace: only its loopback exists there.
    script = f"""
set -e
ip link set lo up
ip route add 224.0.0.0/4 dev lo
'{logger}' --lcm-url='{URL}' -q '{log}' &
pid=$!
sleep 1
'{chil_proto}' lcm-publish --url '{URL}' --count 5
sleep 1
kill -TERM $pid
wait $pid || true
"""
    r = subprocess.run(["unshare", "-n", "sh", "-c", script], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    events = list(lcm.EventLog(str(log), "r"))
    by_channel = {}
    for ev in events:
        by_channel.setdefault(ev.channel, []).append(ev)
    assert sorted(by_channel) == ["ADAPTATION", "ESTIMATOR_STATE", "PLANT_TRUTH", "SHIFT_SUMMARY"]
    truth = [plant_truth_t.decode(ev.data) for ev in by_channel["PLANT_TRUTH"]]
    assert [t.sequence_index for t in truth] == [0, 1, 2, 3, 4]
    assert truth[3].onc_chamber_pa == pytest.approx(3.0e5)
    assert truth[2].onc_region == 3
    shifts = [shift_summary_t.decode(ev.data) for ev in by_channel["SHIFT_SUMMARY"]]
    assert shifts[1].aborted and shifts[1].abort_reason == "stale TCM_Speeds"
    adapt = [adaptation_record_t.decode(ev.data) for ev in by_channel["ADAPTATION"]]
    assert adapt[4].jacobian[1][2] == pytest.approx(2.0) and adapt[4].method == "kalman"
    est = [estimator_state_t.decode(ev.data) for ev in by_channel["ESTIMATOR_STATE"]]
    assert est[2].p_hat_pa == pytest.approx(4.0e5)
    # A layout mismatch fails loudly: the fingerprint check.
    with pytest.raises(ValueError):
        shift_summary_t.decode(by_channel["PLANT_TRUTH"][0].data)
