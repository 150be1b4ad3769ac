"""What PX4 SITL's development dialect adds, asked for by pymavlink on real UDP: CURRENT_MODE
(mode flown, standard mode, mode asked for), AVAILABLE_MODES by index (PX4's
REQUEST_MESSAGE param2: 0 all, 1..N one, past N DENIED as for any request PX4 cannot answer) and PROTOCOL_VERSION."""
from __future__ import annotations

from froshe_flight.mavlink.dialect import mavlink as M
from froshe_flight.mavlink.streams import LISTED_MODES
from froshe_flight.px4.modes import Px4Mode
from tests.sitl_harness import running_fleet
from tests.test_manual_acro import new_pilot  # noqa: F401  (the fixture)


def _replies(pilot, kind, cmd, *params):
    start = len(pilot.msgs)
    result = pilot.command(cmd, *params)
    pilot.fly(0.5)
    return result, [m for m in pilot.msgs[start:] if m.get_type() == kind]


def test_modes_and_protocol_version_as_px4_answers_them(tmp_path, new_pilot):
    with running_fleet(1, speed_factor=4.0, state_dir=tmp_path):
        pilot = new_pilot()
        n = len(LISTED_MODES)
        result, every = _replies(pilot, "AVAILABLE_MODES", M.MAV_CMD_REQUEST_MESSAGE,
                                 M.MAVLINK_MSG_ID_AVAILABLE_MODES, 0)
        assert result == M.MAV_RESULT_ACCEPTED and [m.mode_index for m in every] == list(range(1, n + 1))
        assert {m.number_modes for m in every} == {n} == {13}
        by_mode = {m.custom_mode: m for m in every}
        pos = by_mode[Px4Mode.POSCTL.custom_mode]
        assert pos.standard_mode == M.MAV_STANDARD_MODE_POSITION_HOLD and pos.properties == \
            M.MAV_MODE_PROPERTY_NOT_USER_SELECTABLE                     # no sticks yet
        acro = by_mode[Px4Mode.ACRO.custom_mode]
        assert acro.mode_name == "Acro" and acro.standard_mode == M.MAV_STANDARD_MODE_NON_STANDARD
        assert acro.properties & M.MAV_MODE_PROPERTY_ADVANCED
        follow = by_mode[Px4Mode.AUTO_FOLLOW_TARGET.custom_mode]
        assert follow.mode_name == "Follow Target" and follow.standard_mode == M.MAV_STANDARD_MODE_NON_STANDARD
        rtl = by_mode[Px4Mode.AUTO_RTL.custom_mode]
        assert rtl.standard_mode == M.MAV_STANDARD_MODE_SAFE_RECOVERY and rtl.mode_name == ""
        result, one = _replies(pilot, "AVAILABLE_MODES", M.MAV_CMD_REQUEST_MESSAGE,
                               M.MAVLINK_MSG_ID_AVAILABLE_MODES, 3)
        assert result == M.MAV_RESULT_ACCEPTED and [m.mode_index for m in one] == [3]
        assert one[0].custom_mode == every[2].custom_mode
        result, none = _replies(pilot, "AVAILABLE_MODES", M.MAV_CMD_REQUEST_MESSAGE,
                                M.MAVLINK_MSG_ID_AVAILABLE_MODES, n + 1)
        assert result == M.MAV_RESULT_DENIED and none == []
        result, _ = _replies(pilot, "HEARTBEAT", M.MAV_CMD_REQUEST_MESSAGE, 31999)
        assert result == M.MAV_RESULT_DENIED                         # no such message
        for cmd, params in ((M.MAV_CMD_REQUEST_PROTOCOL_VERSION, (1,)),
                            (M.MAV_CMD_REQUEST_MESSAGE, (M.MAVLINK_MSG_ID_PROTOCOL_VERSION,))):
            result, pv = _replies(pilot, "PROTOCOL_VERSION", cmd, *params)
            assert result == M.MAV_RESULT_ACCEPTED and len(pv) == 1
            assert (pv[0].version, pv[0].min_version, pv[0].max_version) == (200, 100, 200)
        # with the sticks on and a position estimate, Position becomes selectable and the
        # monitor starts; CURRENT_MODE follows a mode change
        assert pilot.fly(60.0, lambda m: m.get_type() == "SYS_STATUS" and
                         m.onboard_control_sensors_health & M.MAV_SYS_STATUS_PREARM_CHECK)
        assert pilot.set_mode(Px4Mode.POSCTL) == M.MAV_RESULT_ACCEPTED
        cur = pilot.fly(6.0, lambda m: m.get_type() == "CURRENT_MODE" and
                        m.custom_mode == Px4Mode.POSCTL.custom_mode)[-1]
        assert cur.standard_mode == M.MAV_STANDARD_MODE_POSITION_HOLD
        assert cur.intended_custom_mode == Px4Mode.POSCTL.custom_mode
        assert pilot.fly(8.0, lambda m: m.get_type() == "AVAILABLE_MODES_MONITOR")
        result, one = _replies(pilot, "AVAILABLE_MODES", M.MAV_CMD_REQUEST_MESSAGE,
                               M.MAVLINK_MSG_ID_AVAILABLE_MODES, LISTED_MODES.index(Px4Mode.POSCTL) + 1)
        assert one[0].custom_mode == Px4Mode.POSCTL.custom_mode and one[0].properties == 0
        monitors = [m.seq for m in pilot.msgs if m.get_type() == "AVAILABLE_MODES_MONITOR"]
        assert monitors and monitors == sorted(monitors) and monitors[0] >= 1
