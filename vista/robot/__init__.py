"""Robot side: MAVLink bridge, waypoint interface, simulated robot adapter."""
