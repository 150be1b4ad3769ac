"""PX4's commander: modes, arming and the commands that change them (`commander`), the arming
checks (`arming_checks`), the failsafe framework (`failsafe`) and the land detector
(`land_detector`), each in a file of its own as PX4 keeps them in folders of their own."""
from froshe_flight.px4.commander.answers import (ACCEPTED, CRITICAL, DENIED, EMERGENCY, FAILED, INFO,
                                                 TEMPORARILY_REJECTED, UNSUPPORTED, WARNING)
from froshe_flight.px4.commander.commander import FORCE_MAGIC, Commander, Home

__all__ = ["ACCEPTED", "CRITICAL", "DENIED", "EMERGENCY", "FAILED", "FORCE_MAGIC", "INFO",
           "TEMPORARILY_REJECTED", "UNSUPPORTED", "WARNING", "Commander", "Home"]
