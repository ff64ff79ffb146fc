"""sitl_mock: a PX4-compatible MAVLink SITL vehicle flying the paper's quadrotor.

It stands in for an autopilot and never imports ``adrc_companion``.
"""
