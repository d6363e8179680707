"""The one place the MAVLink dialect is imported.

``MAVLINK20`` is set before pymavlink is first imported so that any later
``mavutil`` import in the same process (tests, tools) also speaks MAVLink 2.
The autopilot itself uses only the generated codec, never ``mavutil``.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

from pymavlink.dialects.v20 import common as mavlink  # noqa: E402

__all__ = ["mavlink"]
