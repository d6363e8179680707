"""`groundstation.client.VehicleClient` by concern: streams (state, messages, events, waits on a condition), the waits built on them, commands, setpoints, parameters, missions."""
