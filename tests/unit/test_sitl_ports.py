"""``--instance N``: the default port layout and system id are PX4 SITL's.

PX4 (``ROMFS/px4fmu_common/init.d-posix/px4-rc.mavlink`` and ``rcS``) for instance N:

* API/offboard link: binds 14580 + N, pushes to 14540 + N; for N > 9 the remote is
  capped at 14549 ("use the same ports for more than 10 instances to avoid port
  overlaps"), so it never reaches 14550;
* GCS link: binds 18570 + N, pushes to 14550 for every N (where QGroundControl listens);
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


@pytest.mark.parametrize(
    ("instance", "api_remote", "api_local", "gcs_local", "sysid"),
    [
        (0, 14540, 14580, 18570, 1),
        (3, 14543, 14583, 18573, 4),
        (9, 14549, 14589, 18579, 10),
        (10, 14549, 14590, 18580, 11),  # PX4 caps the offboard remote at 14549 above 9
        (99, 14549, 14679, 18669, 100),
    ],
)
def test_default_ports_follow_px4_instance_layout(
    launch, capsys, instance, api_remote, api_local, gcs_local, sysid
):
    server, opened, handlers = launch("--instance", str(instance))
    assert opened == [
        (f"udpout:127.0.0.1:{api_remote}", api_local),  # API / offboard link
        ("udpout:127.0.0.1:14550", gcs_local),  # GCS: remote never shifts
    ]
    assert server.opts.instance == instance and server.opts.sysid == sysid
    assert set(handlers) == {cli.signal.SIGINT, cli.signal.SIGTERM}
    ready = capsys.readouterr().out.splitlines()[0]
    assert f"sysid={sysid} " in ready and f"14550@{gcs_local}" in ready


def test_explicit_ports_and_sysid_override_only_what_they_name(launch):
    server, opened, _ = launch("--instance", "3", "--sysid", "42", "--api-port", "5000")
    assert opened == [("udpout:127.0.0.1:14543", 5000), ("udpout:127.0.0.1:14550", 18573)]
    assert server.opts.sysid == 42
    _, opened, _ = launch("--instance", "3", "--gcs", "none", "--api", "udpin:127.0.0.1:6000")
    assert opened == [("udpin:127.0.0.1:6000", 14583)]
