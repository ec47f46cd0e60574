"""Progress of long stages on stderr (rank 0 only), with wall time per stage."""
import contextlib
import sys
import time


class Progress:
    def __init__(self, enabled: bool = True, stream=None, warnings: bool = True):
        self.enabled, self.warnings = enabled, warnings
        self.stream = stream or sys.stderr
        self.times: dict[str, float] = {}

    def say(self, message: str):
        if self.enabled:
            print(f"ffrf: {message}", file=self.stream, flush=True)

    def warn(self, message: str):
        """Printed even when progress is off (`--quiet`); warnings=False silences it."""
        if self.warnings:
            print(f"ffrf: warning: {message}", file=self.stream, flush=True)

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

