"""MAVSDK 4.x (native binding, ``mavsdk.asyncio``) flies sitl-mock as it flies PX4 SITL."""

from __future__ import annotations

import asyncio

import pytest
from gcs_client import Gcs

mavsdk = pytest.importorskip("mavsdk.asyncio")
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.offboard import (  # noqa: E402
    ActuatorControl,
    ActuatorControlGroup,
    Attitude,
    OffboardAsync,
)
from mavsdk.asyncio.plugins.param import ParamAsync  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync  # noqa: E402

pytestmark = pytest.mark.network
PX4_LAND = (4 << 16) | (6 << 24)


async def first(gen, cond=lambda _: True, timeout: float = 15.0):
    """First item of an async generator that satisfies ``cond``, within ``timeout`` s."""

    async def scan():
        async for item in gen:
            if cond(item):
                return item

    return await asyncio.wait_for(scan(), timeout)


async def session(api_port: int, gcs: Gcs) -> None:
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as sdk:
        handle = await sdk.add_any_connection(f"udpin://127.0.0.1:{api_port}")
        system = await sdk.first_autopilot(timeout_s=10.0)
        assert system is not None
        tel, act, par, off = (
            TelemetryAsync(system),
            ActionAsync(system),
            ParamAsync(system),
            OffboardAsync(system),
        )
        health = await first(tel.subscribe_health(), lambda h: h.is_armable)
        assert health.is_global_position_ok and health.is_home_position_ok
        assert await par.get_param_int("MAV_SYS_ID") == 1
        assert await par.get_param_float("COM_OF_LOSS_T") == pytest.approx(1.0)
        await par.set_param_int("COM_OBL_RC_ACT", 4)  # offboard loss -> land
        assert await par.get_param_int("COM_OBL_RC_ACT") == 4
        assert await par.get_param_float("MOCK_THR_FS") == pytest.approx(2 * 1.65 * 9.81, 1e-5)

        await act.arm()
        await act.takeoff()
        pos = await first(tel.subscribe_position(), lambda p: p.relative_altitude_m > 2.0)
        assert pos.latitude_deg == pytest.approx(47.397742, abs=1e-5)
        assert await first(tel.subscribe_in_air(), bool)

        await off.set_attitude(Attitude(0.0, 0.0, 0.0, 0.55))
        await asyncio.sleep(1.2)  # PX4 wants a second of setpoints before OFFBOARD
        await off.start()
        assert await off.is_active()
        start = (await first(tel.subscribe_position())).relative_altitude_m
        await asyncio.sleep(1.0)
        assert (await first(tel.subscribe_position())).relative_altitude_m > start + 0.1
        vz_before = (await first(tel.subscribe_velocity_ned())).down_m_s
        group = ActuatorControlGroup([0.0, 0.0, 0.0, 0.45, 0.0, 0.0, 0.0, 0.0])
        await off.set_actuator_control(ActuatorControl([group, ActuatorControlGroup([0.0] * 8)]))
        await asyncio.sleep(0.8)
        vz = (await first(tel.subscribe_velocity_ned())).down_m_s
        assert vz > vz_before + 0.4  # throttle below hover (0.5) decelerates the climb

        # Offboard loss: cut MAVSDK's link; the vehicle lands after COM_OF_LOSS_T.
        await sdk.remove_connection(handle)
    hb = await asyncio.to_thread(gcs.recv, "HEARTBEAT", 5.0, lambda m: m.custom_mode == PX4_LAND)
    assert hb is not None  # COM_OBL_RC_ACT = 4: AUTO.LAND


async def takeoff_and_land(api_port: int) -> None:
    cfg = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(cfg) as sdk:
        await sdk.add_any_connection(f"udpin://127.0.0.1:{api_port}")
        system = await sdk.first_autopilot(timeout_s=10.0)
        tel, act = TelemetryAsync(system), ActionAsync(system)
        await act.set_takeoff_altitude(1.0)
        await act.arm()
        await act.takeoff()
        await first(tel.subscribe_position(), lambda p: p.relative_altitude_m > 0.8)
        await act.land()
        assert not await first(tel.subscribe_armed(), lambda a: not a, timeout=20.0)


def test_mavsdk_telemetry_params_offboard_and_loss_failsafe(mock_factory):
    mock = mock_factory()
    gcs = Gcs(mock.gcs_port)
    try:
        asyncio.run(asyncio.wait_for(session(mock.api_port, gcs), 90))
    finally:
        gcs.close()


def test_mavsdk_takeoff_land_disarm(mock_factory):
    mock = mock_factory()
    asyncio.run(asyncio.wait_for(takeoff_and_land(mock.api_port), 60))
