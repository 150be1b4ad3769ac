"""One vehicle's offboard exploration mission, a state machine over MAVLink.

`mission.py` holds the core (the state, the step, the record); each phase lives in a file
named after it, as PX4's navigator keeps one file per mode: `before_flight` (connect, health,
fence, arm), `takeoff`, `streaming` (the guarded setpoints), `exploring`, `returning`,
`landing`, `failsafes` (the mission's guards and PX4's failsafes), `authority` (whose the
vehicle is: pilot, link loss, resume) and `telemetry` (the messages in). `states` names them.
"""
from missions.mission.config import LINK_LOST_S, SETPOINT_HZ, MissionConfig, MissionRecord, mission_area
from missions.mission.mission import Mission
from missions.mission.states import LAND_MODE, OFFBOARD_MODE, State, mode_label

__all__ = ["LAND_MODE", "LINK_LOST_S", "OFFBOARD_MODE", "SETPOINT_HZ", "Mission", "MissionConfig",
           "MissionRecord", "State", "mission_area", "mode_label"]
