"""The ablate study's default sweep, apart from the study so that ``quad-study --help`` need not import it."""

DEFAULT_AXES = ("roll", "pitch", "tilt")
DEFAULT_ANGLES_DEG = (40.0, 50.0, 60.0, 70.0)  # initial angles on every axis, deg
DEFAULT_TRIALS_PER_POINT = 6
