"""Shared fixtures of the Python tests: where the build tree and its binaries are."""
import os
import pathlib
import subprocess

import pytest

SOURCE = pathlib.Path(os.environ.get("CHIL_SOURCE_DIR", pathlib.Path(__file__).resolve().parents[1]))
BUILD = pathlib.Path(os.environ.get("CHIL_BUILD_DIR", SOURCE / "build" / "default"))


@pytest.fixture(scope="session")
def dbc_path():
    return SOURCE / "protocol" / "clutch_hil.dbc"


@pytest.fixture(scope="session")
def chil_proto():
    exe = BUILD / "protocol" / "chil-proto"
    if not exe.exists():
        pytest.fail(f"{exe} not built: run scripts/test (or cmake --build) first")
    return str(exe)


def run(cmd, **kw):
    """Run a command, failing the test with its output when it fails."""
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=kw.pop("timeout", 60), **kw)
    if r.returncode != 0:
        pytest.fail(f"{cmd} exited {r.returncode}\nstdout:\n{r.stdout}\nstderr:\n{r.stderr}")
    return r


@pytest.fixture()
def hub():
    """A socketcand hub (chil-proto hub) on a free loopback port; yields its bus URL."""
    import re
    p = subprocess.Popen([str(BUILD / "protocol" / "chil-proto"), "hub", "--port", "0"], stdout=subprocess.PIPE, text=True)
    port = int(re.search(r":(\d+)", p.stdout.readline()).group(1))
    yield f"socketcand://127.0.0.1:{port}/vcan0"
    p.terminate()
    p.wait(timeout=10)
