"""Bad input is reported as one line naming the field, the value and what is allowed."""


class InputError(ValueError):
    """A user-facing input error; the CLI prints it as one line and exits with code 2."""

    def __init__(self, field: str, value, allowed: str):
        self.field, self.value, self.allowed = field, value, allowed
        super().__init__(f"{field} = {_short(value)}: {allowed}")


def _short(value) -> str:
    text = repr(value) if not isinstance(value, str) else f"'{value}'"
    return text if len(text) <= 80 else text[:77] + "..."
