"""``firmware.py``'s pieces that need no firmware: the PX4 shadow tree of a copied ``bin``
folder, where the launchers are looked for, and the instance picker's tests."""

from __future__ import annotations

import os
import socket

import firmware
import pytest


def fake_px4(root):
    """A ``px4`` folder as the copy left it: the binary, 3-byte ``px4`` command files, a
    real script, ``etc``."""
    (root / "bin").mkdir(parents=True)
    (root / "etc" / "init.d-posix").mkdir(parents=True)
    (root / "bin" / "px4").write_bytes(b"\x7fELF...")
    for name in ("px4-param", "px4-commander"):
        (root / "bin" / name).write_bytes(b"px4")
    (root / "bin" / "px4-alias.sh").write_text("alias param='px4-param'\n")
    return root


def test_shadow_links_commands_to_px4_and_keeps_the_rest(tmp_path):
    root = fake_px4(tmp_path / "px4")
    assert [p.name for p in firmware.px4_broken_commands(root / "bin")] == [
        "px4-commander",
        "px4-param",
    ]
    shadow = firmware.px4_shadow(root, tmp_path / "shadow")
    b = shadow / "bin"
    assert os.readlink(b / "px4-param") == "px4"
    assert (b / "px4-param").resolve() == (root / "bin" / "px4").resolve()
    assert (b / "px4").resolve() == (root / "bin" / "px4").resolve()
    assert (b / "px4-alias.sh").resolve() == (root / "bin" / "px4-alias.sh").resolve()
    assert (shadow / "etc" / "init.d-posix").is_dir()
    # an intact folder (real symlinks) has nothing to shadow
    intact = tmp_path / "intact" / "bin"
    intact.mkdir(parents=True)
    (intact / "px4").write_bytes(b"\x7fELF")
    (intact / "px4-param").symlink_to("px4")
    assert firmware.px4_broken_commands(intact) == []


def test_launcher_missing_says_where(tmp_path, monkeypatch):
    monkeypatch.delenv("ADRC_PX4_SIH", raising=False)
    monkeypatch.setenv("ADRC_AUTOPILOTS", str(tmp_path))
    assert firmware.required()
    with pytest.raises(firmware.FirmwareMissing, match=r"px4-sih not found .*ADRC_AUTOPILOTS"):
        firmware.find_launcher("px4")
    script = tmp_path / "my-px4"
    script.write_text("#!/bin/sh\n")
    monkeypatch.setenv("ADRC_PX4_SIH", str(script))
    with pytest.raises(firmware.FirmwareMissing, match="not executable"):
        firmware.find_launcher("px4")
    script.chmod(0o755)
    assert firmware.find_launcher("px4") == script
    monkeypatch.delenv("ADRC_AUTOPILOTS")
    assert not firmware.required()
    assert firmware.autopilots_dir() == firmware.REPO.parent / "shared" / "autopilots"


def test_instance_picker_sees_a_port_in_use():
    # find an instance whose ports are free now, then hold one of them
    n = next(i for i in range(40, 60) if firmware.arducopter_instance_free(i))
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", firmware.arducopter_ports(n)["serial1"]))
        assert not firmware.arducopter_instance_free(n)
    n = next(i for i in range(40, 60) if firmware.px4_instance_free(i))
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", firmware.px4_ports(n)["api_remote"]))
        assert not firmware.px4_instance_free(n)
