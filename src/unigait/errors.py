"""Exceptions a user can act on.  The CLI turns them into a one-line message and exit status 2."""


class UnigaitError(Exception):
    """Base class of every error that is the user's input, not a bug in unigait."""


class RobotSpecError(UnigaitError):
    """A URDF or robot spec file that cannot describe a biped unigait can plan for."""


class ParameterError(UnigaitError):
    """A gait parameter outside its allowed range, or parameters that contradict each other."""
