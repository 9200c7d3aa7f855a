"""The flat methods of ``gcs.client.Vehicle`` (``arm()``, ``set_param()``, ``upload_mission()``…): one-line
delegations to its services ``action``, ``param``, ``mission`` and ``commands``, as MAVSDK's ``drone.action`` etc."""

from __future__ import annotations

from collections.abc import Sequence

from gcs.client.actions import Actions
from gcs.client.commands import Commands
from gcs.client.missions import Missions
from gcs.client.params import Params
from link.command import CommandResult
from link.mission import MISSION, MissionItem, MissionTimeouts
from link.profile import GustCommand


class FlatApi:
    """Mixed into ``Vehicle``: the services are its attributes."""

    action: Actions
    param: Params
    mission: Missions
    commands: Commands


    async def command(self, command: int, *params: float, use_int: bool = False, frame: int = 0,
                      component: int | None = None) -> CommandResult:
        """``commands.command``: any command and its final ACK (errors: ``Commands.command``)."""
        return await self.commands.command(command, *params, use_int=use_int, frame=frame,
                                           component=component)

    async def arm(self) -> None:
        await self.action.arm()

    async def disarm(self) -> None:
        await self.action.disarm()

    async def takeoff(self, alt_m: float | None = None) -> None:
        await self.action.takeoff(alt_m)

    async def land(self) -> None:
        await self.action.land()

    async def rtl(self) -> None:
        await self.action.rtl()

    async def hold(self) -> None:
        await self.action.hold()

    async def set_mode(self, main_mode: int, sub_mode: int = 0) -> None:
        await self.action.set_mode(main_mode, sub_mode)

    async def goto(self, e_m: float, n_m: float, u_m: float, *, yaw_deg: float | None = None) -> None:
        await self.action.goto(e_m, n_m, u_m, yaw_deg=yaw_deg)

    async def start_mission(self) -> None:
        await self.action.start_mission()

    async def set_message_rate(self, msg_id: int, hz: float) -> None:
        await self.action.set_message_rate(msg_id, hz)

    async def gust(self, min_m_s: float, max_m_s: float, from_deg: float, duration_s: float = 0.0,
                   vertical_m_s: float = 0.0) -> None:
        await self.action.gust(min_m_s, max_m_s, from_deg, duration_s, vertical_m_s)

    async def send_gust(self, gust: GustCommand) -> None:
        await self.action.send_gust(gust)

    async def clear_gust(self) -> None:
        await self.action.clear_gust()

    async def set_law(self, name: str) -> None:
        await self.action.set_law(name)

    def set_objective(self, e_m: float, n_m: float, u_m: float) -> None:
        self.action.set_objective(e_m, n_m, u_m)

    async def get_param(self, name: str, *, component: int | None = None) -> float:
        return await self.param.get(name, component=component)

    async def set_param(self, name: str, value: float, *, component: int | None = None) -> None:
        await self.param.set(name, value, component=component)

    async def get_all_params(self, *, component: int | None = None) -> dict[str, float]:
        return await self.param.get_all(component=component)

    def param_type(self, name: str, *, component: int | None = None) -> int | None:
        return self.param.type_of(name, component=component)

    async def upload_mission(self, items: Sequence[MissionItem], *, timeouts: MissionTimeouts | None = None,
                             mission_type: int = MISSION) -> None:
        await self.mission.upload(items, timeouts=timeouts, mission_type=mission_type)

    async def download_mission(self, *, timeouts: MissionTimeouts | None = None,
                               mission_type: int = MISSION) -> list[MissionItem]:
        return await self.mission.download(timeouts=timeouts, mission_type=mission_type)

    async def clear_mission(self, *, timeouts: MissionTimeouts | None = None, mission_type: int = MISSION) -> None:
        await self.mission.clear(timeouts=timeouts, mission_type=mission_type)

    @property
    def mission_timeouts(self) -> MissionTimeouts:
        """``mission.timeouts``: the timeouts of mission operations; assign another to change them."""
        return self.mission.timeouts

    @mission_timeouts.setter
    def mission_timeouts(self, timeouts: MissionTimeouts) -> None:
        self.mission.timeouts = timeouts
