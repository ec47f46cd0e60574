"""Progress of long stages on stderr (rank 0 only), with wall time per stage."""
import contextlib
import sys
import time


class Progress:
    def __init__(self, enabled: bool = True, stream=None, warnings: bool = True, context: str = "", _warned=None):
        self.enabled, self.warnings, self.context = enabled, warnings, context
        self.stream = stream or sys.stderr
        self.times: dict[str, float] = {}
        self._warned = set() if _warned is None else _warned     # shared with `within`'s copies

    def within(self, context: str) -> "Progress":
        """The same output, each line saying what it belongs to (e.g. a model built for an estimate)."""
        return Progress(self.enabled, self.stream, self.warnings, f"{self.context}{context}: ", self._warned)

    def say(self, message: str):
        if self.enabled:
            print(f"ffrf: {self.context}{message}", file=self.stream, flush=True)

    def muted(self) -> "Progress":
        """The same warnings (said once with this one's), no progress lines."""
        return Progress(False, self.stream, self.warnings, self.context, self._warned)

    def warn(self, message: str):
        """Printed even when progress is off (`--quiet`), each message once across this object's
        `within` and `muted` copies (an error estimate's runs would repeat their model's warnings);
        warnings=False silences it."""
        if self.warnings and message not in self._warned:
            self._warned.add(message)
            print(f"ffrf: warning: {self.context}{message}", file=self.stream, flush=True)

    @contextlib.contextmanager
    def stage(self, name: str, what: str = ""):
        """Time a stage; the body may set `info['done']` to a summary printed at the end."""
        info = {"done": ""}
        self.say(f"{what or name} ...")
        t0 = time.perf_counter()
        yield info
        dt = time.perf_counter() - t0
        self.times[name] = self.times.get(name, 0.0) + dt
        self.say(f"{what or name}: {info['done'] + ', ' if info['done'] else ''}{dt:.2f} s")

