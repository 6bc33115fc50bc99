"""One hierarchy for input that cannot be used. Each is reported in one line, exit code 2,
before anything runs; the message says what is wrong and, where it helps, what would do."""


class BenchmarkError(ValueError):
    """Input that cannot be used, with the reason."""


class UsageError(BenchmarkError):
    """A command-line option or argument."""


class UnknownSystem(BenchmarkError):
    """A system name or import path that names no system."""


class SpecError(BenchmarkError):
    """A benchmark file: unreadable, malformed, or not fitting its system."""


class GridError(SpecError):
    """The grid of initial states."""


class ControllerError(SpecError):
    """A controller's name, type or gains."""


class SensingError(SpecError):
    """A control period, delay or noise setting."""


class OutputError(BenchmarkError):
    """An output folder or file that cannot be written."""


class ResourceError(BenchmarkError):
    """A run larger than this machine can hold."""


def check_keys(given, allowed, where: str, error: type[BenchmarkError] = SpecError) -> None:
    """`error` naming the first key of `given` that is not `allowed`, and the nearest valid
    one: a misspelt key must not be ignored for a default."""
    from difflib import get_close_matches

    allowed = list(allowed)
    for key in given:
        if key not in allowed:
            near = get_close_matches(str(key), allowed, n=1, cutoff=0.5)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise error(f"{where}: unknown key {key!r}{hint} (valid: {', '.join(allowed)})")
