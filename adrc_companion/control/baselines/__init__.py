"""The controllers compared in Table 4, one file each; ``CONTROLLERS`` maps a name to its builder.

A builder takes the ``Config`` and returns a ``CascadeSpec``; adding a
controller is a new file here and a line below.
"""

from __future__ import annotations

from collections.abc import Callable

from ...config import Config
from ..cascade import CascadeSpec
from . import adrc, proposed

CONTROLLERS: dict[str, Callable[[Config], CascadeSpec]] = {
    "Proposed": proposed.build,
    "ADRC": adrc.build,
}
