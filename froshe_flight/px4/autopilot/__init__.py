"""The emulated PX4 autopilot of one vehicle (`autopilot`: links, streams, dispatch), with what
PX4's mavlink receiver does in parts of its own: `commands` (COMMAND_LONG / COMMAND_INT and their
ACKs), `offboard_input` (setpoints and sticks), `mission_transfer` (mission and fence upload)."""
from froshe_flight.px4.autopilot.autopilot import Autopilot
from froshe_flight.px4.autopilot.commands import _COMMANDS

__all__ = ["Autopilot", "_COMMANDS"]
