"""The flight software PX4 would run on the vehicle, one module per PX4 module.

It sees sensor samples, parameters and the clock, never the simulated world: nothing here
imports `froshe_flight.sim` (a test holds the rule). Data crosses in the typed messages of
`froshe_flight.msg` (PX4's uORB topics, kept apart from both sides as PX4's `msg/`).
"""
