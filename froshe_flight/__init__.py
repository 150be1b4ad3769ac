"""froshe-flight: a PX4-SITL-style flight stack on JSBSim."""
