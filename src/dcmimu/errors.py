"""Exceptions and warnings of dcmimu."""


class InputError(ValueError):
    """Input that cannot be used as given (shape, length, timing, file contents).

    The message is one line that names the problem; the command line prints it and
    exits with status 2.
    """


class DcmimuWarning(UserWarning):
    """Something about the input looks wrong but the computation went on."""


class UnitsWarning(DcmimuWarning):
    """The magnitudes suggest other units than the ones assumed."""


class TimingWarning(DcmimuWarning):
    """The timestamps or the samples look odd: gaps, heavy jitter, an implausible rate, a
    saturated gyroscope."""
