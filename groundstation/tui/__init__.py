"""The terminal ground station (``quad-gcs``): a Textual app on `groundstation.client.VehicleClient`."""
