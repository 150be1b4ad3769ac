"""Ground station: coordinates a fleet of vehicles over MAVLink."""
