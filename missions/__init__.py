"""Offboard missions: link, mapping, frontiers, planning and exploration strategies."""
