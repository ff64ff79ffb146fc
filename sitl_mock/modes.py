"""Flight modes and their HEARTBEAT encodings for the PX4 and ArduPilot flavours.

The vehicle works with one internal ``Mode``; only the wire encoding
differs. PX4 packs ``custom_mode`` as ``main << 16 | sub << 24`` (main
mode in bits 16-23, sub mode in bits 24-31; px4_custom_mode.h); ArduCopter
sends its mode number as ``custom_mode``.
"""

from __future__ import annotations

import enum


class Mode(enum.Enum):
    """Internal flight modes (named after PX4's navigation states)."""

    MANUAL = "MANUAL"
    STABILIZED = "STABILIZED"
    ACRO = "ACRO"
    ALTCTL = "ALTCTL"
    POSCTL = "POSCTL"
    HOLD = "AUTO.LOITER"
    LOITER = "LOITER"  # ArduCopter's LOITER (5): holds as HOLD does without sticks
    TAKEOFF = "AUTO.TAKEOFF"
    LAND = "AUTO.LAND"
    RTL = "AUTO.RTL"
    OFFBOARD = "OFFBOARD"


#: PX4 main and sub mode numbers (px4_custom_mode.h).
PX4_MODES: dict[Mode, tuple[int, int]] = {
    Mode.MANUAL: (1, 0),
    Mode.ALTCTL: (2, 0),
    Mode.POSCTL: (3, 0),
    Mode.TAKEOFF: (4, 2),
    Mode.HOLD: (4, 3),
    Mode.RTL: (4, 5),
    Mode.LAND: (4, 6),
    Mode.ACRO: (5, 0),
    Mode.OFFBOARD: (6, 0),
    Mode.STABILIZED: (7, 0),
}

#: ArduCopter mode numbers; GUIDED (4) is external control, and takeoff happens in it.
ARDUPILOT_MODES: dict[Mode, int] = {
    Mode.STABILIZED: 0,
    Mode.ACRO: 1,
    Mode.ALTCTL: 2,
    Mode.OFFBOARD: 4,
    Mode.HOLD: 17,  # BRAKE: holds the position without sticks, as the mock's HOLD does
    Mode.LOITER: 5,
    Mode.RTL: 6,
    Mode.LAND: 9,
    Mode.POSCTL: 16,
    Mode.TAKEOFF: 4,
}
#: Other ArduCopter numbers the mock takes (none at present).
ARDUPILOT_ALIASES: dict[int, Mode] = {}


def px4_custom_mode(mode: Mode) -> int:
    """HEARTBEAT.custom_mode of a mode for PX4."""
    main, sub = PX4_MODES[mode]
    return (main << 16) | (sub << 24)


def px4_mode_from(main: int, sub: int) -> Mode | None:
    """The mode of PX4 main/sub numbers (AUTO with sub 0 is HOLD); None if unknown."""
    if main == 4 and sub == 0:
        return Mode.HOLD
    for mode, (m, s) in PX4_MODES.items():
        if m == main and (s == sub or (s == 0 and main != 4)):
            return mode
    return None


def custom_mode(flavour: str, mode: Mode) -> int:
    """HEARTBEAT.custom_mode for ``flavour`` (``"px4"`` or ``"ardupilot"``)."""
    if flavour == "ardupilot":
        return ARDUPILOT_MODES.get(mode, ARDUPILOT_MODES[Mode.HOLD])
    return px4_custom_mode(mode)


def mode_from_custom(flavour: str, value: int) -> Mode | None:
    """Decode SET_MODE.custom_mode (PX4's 32-bit packing or ArduCopter's number)."""
    if flavour == "ardupilot":
        found = next((m for m, n in ARDUPILOT_MODES.items() if n == value), None)
        return found or ARDUPILOT_ALIASES.get(value)
    return px4_mode_from((value >> 16) & 0xFF, (value >> 24) & 0xFF)
