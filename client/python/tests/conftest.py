"""Real motionmapd daemons for the tests: the binary from $MOTIONMAP_DAEMON (default
target/debug/motionmapd of the workspace), on a synthetic archive it writes itself (--demo),
on ephemeral ports."""

from __future__ import annotations

import os
import pathlib
import re
import subprocess
import time

import pytest

import motionmap

ROOT = pathlib.Path(__file__).resolve().parents[3]
TOKEN = "py-team-token.7"


def daemon_binary() -> pathlib.Path:
    path = pathlib.Path(os.environ.get("MOTIONMAP_DAEMON", ROOT / "target/debug/motionmapd"))
    if not path.exists():
        pytest.fail(f"{path} is missing: build it with `cargo build --bin motionmapd`")
    return path


class Daemon:
    """A running motionmapd; ``target`` is its gRPC host:port, ``http`` its web address."""

    def __init__(self, tmp: pathlib.Path, *extra: str):
        self.log = tmp / "daemon.log"
        self.proc = subprocess.Popen(
            [
                str(daemon_binary()),
                "--archive", str(tmp / "takes"),
                "--db", str(tmp / "index.redb"),
                "--demo",
                "--epochs", "40",
                "--settle-ms", "150",
                "--listen", "127.0.0.1:0",
                "--http", "127.0.0.1:0",
                *extra,
            ],
            stdout=subprocess.PIPE,
            stderr=open(self.log, "w"),
            text=True,
        )
        line = self.proc.stdout.readline()
        m = re.match(r"motionmapd listening grpc=(\S+) http=(\S+)", line)
        if not m:
            self.stop()
            pytest.fail(f"motionmapd did not start: {line!r}\n{self.log.read_text()}")
        self.target, self.http = m.group(1), m.group(2)

    def wait_settled(self, client: motionmap.Client, secs: float = 120) -> motionmap.Status:
        deadline = time.monotonic() + secs
        while True:
            s = client.status()
            if s.settled and s.generation > 0:
                return s
            if time.monotonic() > deadline:
                pytest.fail(f"not settled after {secs} s: {s}\n{self.log.read_text()}")
            time.sleep(0.1)

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(20)
        except subprocess.TimeoutExpired:
            self.proc.kill()


@pytest.fixture(scope="session")
def daemon(tmp_path_factory):
    d = Daemon(tmp_path_factory.mktemp("open"))
    with motionmap.Client(d.target) as c:
        d.wait_settled(c)
    yield d
    d.stop()


@pytest.fixture(scope="session")
def team_daemon(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("team")
    (tmp / "token").write_text(f"  {TOKEN}\n")
    d = Daemon(tmp, "--token-file", str(tmp / "token"))
    with motionmap.Client(d.target, token=TOKEN) as c:
        d.wait_settled(c)
    yield d
    d.stop()


@pytest.fixture
def client(daemon):
    with motionmap.Client(f"http://{daemon.target}") as c:
        yield c
