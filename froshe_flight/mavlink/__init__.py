"""MAVLink side of the emulated autopilot: transports, links, streams, protocols."""
