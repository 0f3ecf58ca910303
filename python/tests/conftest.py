"""Fixtures: the package laid out from this checkout by build_backend (or, with
RAPIDPLAN_TEST_INSTALLED=1, the installed package), and real rapidplan-server processes on
loopback ports (RAPIDPLAN_SERVER_BINARY, default build/server/rapidplan-server)."""

import os
import subprocess
import sys
import tempfile

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
PYTHON_DIR = os.path.dirname(HERE)
ROOT = os.path.dirname(PYTHON_DIR)

if not os.environ.get("RAPIDPLAN_TEST_INSTALLED"):
    sys.path.insert(0, os.path.join(PYTHON_DIR, "build_backend"))
    import rapidplan_build  # noqa: E402

    _tree = tempfile.mkdtemp(prefix="rapidplan-python-")
    rapidplan_build.build_tree(_tree)
    sys.path.insert(0, _tree)

SERVER = os.environ.get("RAPIDPLAN_SERVER_BINARY",
                        os.path.join(ROOT, "build", "server", "rapidplan-server"))


class Server:
    """rapidplan-server --listen 127.0.0.1:0 ARGS, stopped (SIGTERM, then SIGKILL) at the end."""

    def __init__(self, *args):
        self.process = subprocess.Popen([SERVER, "--listen", "127.0.0.1:0"] + list(args),
                                        stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                        text=True)
        self.address = None
        for line in self.process.stdout:
            if line.startswith("listening on "):
                self.address = line.split()[-1]
                break
        if self.address is None:
            self.stop()
            raise RuntimeError("rapidplan-server did not start")

    def stop(self):
        self.process.terminate()
        try:
            self.process.wait(timeout=15)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()


@pytest.fixture(scope="module")
def server():
    s = Server("--threads", "2", "--max-check-items", "5000")
    yield s
    s.stop()


@pytest.fixture(scope="module")
def second_server():
    s = Server("--threads", "1", "--max-check-items", "5000")
    yield s
    s.stop()
