"""Bad input is reported as one line naming the field, the value and what is allowed."""


class InputError(ValueError):
    """A user-facing input error; the CLI prints it as one line and exits with code 2."""

    def __init__(self, field: str, value, allowed: str):
        self.field, self.value, self.allowed = field, value, allowed
        super().__init__(f"{field} = {_short(value)}: {allowed}")


def _short(value) -> str:
    """The value in the message: text (a path, a name) whole unless very long or on several
    lines (or with other control characters), other values' repr cut at 80 characters."""
    if isinstance(value, str) and value.isprintable() and len(value) <= 400:
        return f"'{value}'"
    text = repr(value)                          # newlines and other controls escaped: one line
    return text if len(text) <= 80 else text[:77] + "..."


def did_you_mean(word, options) -> str:
    """"did you mean 'x'? " for the closest of `options` to a mistyped `word`, else ""."""
    import difflib
    if not isinstance(word, str):
        return ""
    close = difflib.get_close_matches(word, [str(o) for o in options], n=1, cutoff=0.6)
    return f"did you mean '{close[0]}'? " if close else ""


class UnusableFile(InputError):
    """A file that is there but cannot be used (corrupt, inconsistent, of an older format): one
    line naming it, what is wrong and the remedy. `problem` alone says what is wrong: where the
    file is a build-cache entry it is rebuilt instead, with `problem` said in a warning."""

    def __init__(self, kind: str, path, problem: str, remedy: str):
        self.path, self.problem = str(path), problem
        super().__init__(kind, str(path), f"{problem}; {remedy}")


class SimulationError(RuntimeError):
    """A run that cannot go on; the message names the time, the residual and a likely cause."""
