"""Navigation features beside the mode machine: geofence, rally points, orbit, follow target."""
