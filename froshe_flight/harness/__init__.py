"""The lockstep harness: the one package (with the CLI) that joins both sides.

It builds the simulated world and fleet (`froshe_flight.sim`, the `sitl` program), connects one
mission per vehicle and the coordinator over in-memory MAVLink links, and measures the truth no
strategy sees (collisions, true coverage) for `froshe explore` and the benchmarks.
`ground_station/` and `missions/` keep only what also runs against real vehicles.
"""
