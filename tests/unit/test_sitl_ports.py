"""``--instance N``: the default port layout and system id are PX4 SITL's.

PX4 (``ROMFS/px4fmu_common/init.d-posix/px4-rc.mavlink`` and ``rcS``) for instance N, with
its base ports as ``sitl_mock.server`` names them (``API_REMOTE``, ``API_LOCAL``,
``GCS_LOCAL``, ``GCS_REMOTE``, PX4's values):

* API/offboard link: binds API_LOCAL + N, pushes to API_REMOTE + N; for N > 9 the remote
  is capped at API_REMOTE + 9 ("use the same ports for more than 10 instances to avoid
  port overlaps"), so it never reaches GCS_REMOTE;
* GCS link: binds GCS_LOCAL + N, pushes to GCS_REMOTE for every N (where QGroundControl
  listens);
* ``MAV_SYS_ID`` = 1 + N.

No socket is opened: ``open_link`` is replaced by a recorder, and ``Server.run`` returns
at once, so ``cli.main`` builds the real ``Server`` from the real command line.
"""

from __future__ import annotations

from typing import Any

import pytest

from sitl_mock import cli
from sitl_mock import server as server_mod


class FakeLink:
    def __init__(self, url: str, port: int) -> None:
        self.url, self.port = url, port

    def describe(self) -> str:
        return f"{self.url}@{self.port}"

    def sockets(self) -> list[Any]:
        return []

    def close(self) -> None:
        pass


@pytest.fixture
def launch(monkeypatch):
    """``launch(*argv)`` -> (the Server main() built, [(url, local port) opened], handlers)."""
    opened: list[tuple[str, int]] = []
    built: list[server_mod.Server] = []
    handlers: dict[int, Any] = {}

    def fake_open(url: str, port: int) -> FakeLink:
        opened.append((url, port))
        return FakeLink(url, port)

    class NoRun(server_mod.Server):
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            super().__init__(*args, **kwargs)
            built.append(self)

        def run(self) -> None:
            pass

    monkeypatch.setattr(server_mod, "open_link", fake_open)
    monkeypatch.setattr(cli, "Server", NoRun)
    # Keep main() from replacing the test process's own SIGINT/SIGTERM handlers.
    monkeypatch.setattr(cli.signal, "signal", lambda sig, handler: handlers.update({sig: handler}))

    def run(*argv: str):
        opened.clear()
        built.clear()
        assert cli.main(list(argv)) == 0
        (server,) = built
        return server, list(opened), dict(handlers)

    return run


API_REMOTE, API_LOCAL = server_mod.API_REMOTE, server_mod.API_LOCAL
GCS_REMOTE, GCS_LOCAL = server_mod.GCS_REMOTE, server_mod.GCS_LOCAL


def test_the_offboard_remotes_of_ten_instances_stay_below_the_ground_station_port():
    assert API_REMOTE + 9 < GCS_REMOTE


@pytest.mark.parametrize(
    ("instance", "remote_offset", "sysid"),
    [(0, 0, 1), (3, 3, 4), (9, 9, 10), (10, 9, 11), (99, 9, 100)],  # capped above 9
)
def test_default_ports_follow_px4_instance_layout(launch, capsys, instance, remote_offset, sysid):
    server, opened, handlers = launch("--instance", str(instance))
    gcs_local = GCS_LOCAL + instance
    assert opened == [
        (f"udpout:127.0.0.1:{API_REMOTE + remote_offset}", API_LOCAL + instance),  # offboard
        (f"udpout:127.0.0.1:{GCS_REMOTE}", gcs_local),  # GCS: remote never shifts
    ]
    assert server.opts.instance == instance and server.opts.sysid == sysid
    assert set(handlers) == {cli.signal.SIGINT, cli.signal.SIGTERM}
    ready = capsys.readouterr().out.splitlines()[0]
    assert f"sysid={sysid} " in ready and f"{GCS_REMOTE}@{gcs_local}" in ready


def test_explicit_ports_and_sysid_override_only_what_they_name(launch):
    server, opened, _ = launch("--instance", "3", "--sysid", "42", "--api-port", "5000")
    assert opened == [
        (f"udpout:127.0.0.1:{API_REMOTE + 3}", 5000),
        (f"udpout:127.0.0.1:{GCS_REMOTE}", GCS_LOCAL + 3),
    ]
    assert server.opts.sysid == 42
    _, opened, _ = launch("--instance", "3", "--gcs", "none", "--api", "udpin:127.0.0.1:6000")
    assert opened == [("udpin:127.0.0.1:6000", API_LOCAL + 3)]
