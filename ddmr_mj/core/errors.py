"""The library's exceptions: every bad input raises DdmrError with a one-line message."""


class DdmrError(ValueError):
    """A bad model file, robot, parameter or configuration; the message names the problem."""


class Interrupted(BaseException):
    """A SIGINT (Ctrl-C) or SIGTERM arrived (:func:`ddmr_mj.cli.run_main` raises it from its handler).

    It unwinds like KeyboardInterrupt, so run folders clean up; ``note`` says what became of the
    run for the one line the command prints, and is set by whoever holds the run's folder.
    """

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum
        self.note = "nothing was written"
