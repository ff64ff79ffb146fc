"""Conformance: the scenarios of ``conformance.py`` against sitl-mock and the real firmware.

* Mock half (marker ``network``, runs everywhere): each sequence on a fresh mock of the
  right flavour; every row must equal what the firmware answered (``conformance.REAL``) or
  the documented deliberate difference (``conformance.DIFFERENCES``); the bad-input rows
  (never sent to real PX4: it stores -inf and exits) must be refused.
* Real half (marker ``autopilot``): two PX4 SIH (one stays on the ground, one flies) and one
  ArduCopter boot in parallel; each runs its sequence once; the outcomes must equal
  ``conformance.REAL`` (so the record, and through it the mock half, follows the firmware),
  and a fresh mock run beside them must match them row by row.
"""

from __future__ import annotations

import json
import os
import threading

import conformance
import firmware
import pytest

FIRMWARE_SEQUENCES = ("px4_ground", "px4_flight", "copter")
KIND = {"px4_ground": "px4", "px4_flight": "px4", "copter": "arducopter"}


def _mock_check(seq: str, got: dict[str, str]) -> list[str]:
    wrong = []
    for row, real in conformance.REAL[seq].items():
        want = conformance.expected_mock(seq, row)
        if got.get(row) != want:
            wrong.append(f"{row}: mock {got.get(row)!r}, want {want!r} (firmware {real!r})")
    return wrong


@pytest.mark.network
@pytest.mark.parametrize("seq", FIRMWARE_SEQUENCES)
def test_mock_matches_firmware(mock_factory, seq):
    got = conformance.run_mock(seq, mock_factory)
    assert not _mock_check(seq, got), got


@pytest.mark.network
@pytest.mark.parametrize("flavour", ["px4", "ardupilot"])
def test_mock_refuses_bad_input(mock_factory, flavour):
    got = conformance.run_mock(f"bad_input_{flavour}", mock_factory)
    assert got == conformance.MOCK_ONLY


@pytest.fixture(scope="module")
def real_outcomes(tmp_path_factory):
    """Each firmware sequence on its own fresh firmware, all booting and running at once."""
    wanted = [("px4", "px4_ground"), ("px4", "px4_flight"), ("arducopter", None)]
    out: dict[str, dict | BaseException] = {}

    def run(seq: str, boot: firmware.Booted) -> None:
        try:
            fw = boot.get()
            kind = "px4" if fw.kind == "px4" else "copter"
            c = conformance.Client(fw.url, kind)
            try:
                if seq == "px4_ground":
                    out[seq] = conformance.px4_ground(
                        c, firmware.px4_ports(fw.instance)["api_local"]
                    )
                elif seq == "px4_flight":
                    out[seq] = conformance.px4_flight(c)
                else:
                    out[seq] = conformance.copter(c)
            finally:
                c.close()
        except BaseException as exc:  # handed to the test
            out[seq] = exc

    with firmware.booted(wanted, tmp_path_factory.mktemp("conformance")) as boots:
        threads = []
        for (_kind, label), boot in boots.items():
            seq = label or "copter"
            threads.append(threading.Thread(target=run, args=(seq, boot), daemon=True))
            threads[-1].start()
        for t in threads:
            t.join(firmware.PX4_READY_TIMEOUT_S + 180.0)
    if os.environ.get("ADRC_CONFORMANCE_OUT"):
        with open(os.environ["ADRC_CONFORMANCE_OUT"], "w") as f:
            json.dump(
                {k: v if isinstance(v, dict) else repr(v) for k, v in out.items()}, f, indent=1
            )
    return out


@pytest.mark.autopilot
@pytest.mark.network
@pytest.mark.slow
@pytest.mark.parametrize("seq", FIRMWARE_SEQUENCES)
def test_firmware_and_mock_agree(real_outcomes, mock_factory, seq):
    firmware.require(KIND[seq])
    real = real_outcomes.get(seq)
    if isinstance(real, BaseException):
        raise real
    assert real is not None, f"{seq}: the firmware sequence did not finish"
    assert real == conformance.REAL[seq], "the firmware no longer answers as recorded"
    got = conformance.run_mock(seq, mock_factory)
    wrong = [
        f"{row}: mock {got.get(row)!r}, firmware {value!r}"
        for row, value in real.items()
        if got.get(row) != conformance.expected_mock(seq, row)
    ]
    assert not wrong
