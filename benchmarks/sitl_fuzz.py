"""Fuzz count: hostile datagrams sent to sitl-mock, then check it still arms and answers.

Run: ``python benchmarks/sitl_fuzz.py [--datagrams N]``.
"""

from __future__ import annotations

import argparse
import os
import random
import socket
import sys
import time
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "integration"))

import test_sitl_fuzz
from gcs_client import Gcs

from sitl_mock.process import MockProcess


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--datagrams", type=int, default=20000)
    args = ap.parse_args()
    test_sitl_fuzz.DATAGRAMS = args.datagrams
    mock = MockProcess()
    gcs = Gcs(mock.api_port)
    try:
        gcs.heartbeat()
        frames = test_sitl_fuzz.hostile_frames(random.Random(99))
        t0 = time.perf_counter()
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            for i, f in enumerate(frames):
                s.sendto(f, ("127.0.0.1", mock.gcs_local))
                if i % 50 == 49:
                    time.sleep(0.002)
        wall = time.perf_counter() - t0
        time.sleep(0.5)
        alive = gcs.latest("HEARTBEAT", 3) is not None
        armed = gcs.arm()
    finally:
        gcs.close()
        code, err = mock.stop()
    print(f"fuzz: {len(frames)} datagrams in {wall:.1f} s; heartbeat {alive}, arm -> {armed}; "
          f"exit {code}; traceback in stderr: {'Traceback' in err}")  # fmt: skip


if __name__ == "__main__":
    main()
