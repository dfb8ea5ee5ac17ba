"""The library's one exception type: every bad input raises it with a one-line message."""


class DdmrError(ValueError):
    """A bad model file, robot, parameter or configuration; the message names the problem."""
