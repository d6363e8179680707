"""What both ends of the link share, and all the ground station may import of the autopilot: the MAVLink
dialect and codec, signing, the parameter and mission encodings, the transport (URLs, UDP and TCP
endpoints) and the command-line argument types every tool uses."""
