"""Speed–accuracy studies (docs/design.md section 5): a grid of scene variants ("knobs"), each run's
error against a converged reference and its cost, as tables and a Pareto plot.

Functions on dicts and arrays; the processes that run the grid are in ffrf/study_runner.py.

A knob is a dotted scene field as `--vary` writes it: ``solver.dt``, ``bodies.rod.mesh.size``
(bodies, sensors and forces by name, joints by index: ``joints.0.drive.speed``), or the shorthand
``modes``: ``reduction.modes`` of every flexible body. Every grid point is validated through the
scene schema, so an unknown field or a bad value is the schema's one-line error.
"""
from __future__ import annotations

import copy
import itertools
import math
import tomllib
from dataclasses import dataclass

import numpy as np

from contracts.errors import InputError
from contracts.scene import Scene, scene_from_dict

MODES = "modes"

# "finest" per knob: the value that is closest to the converged solution. rho_inf: 1 is the
# non-dissipative member of the generalised-α family (no amplitude error on any mode).
FINER = {"min": ("solver.dt", "solver.tol", ".mesh.size", ".mesh_size"),
         "max": (MODES, ".reduction.modes", ".mesh.order", ".elements", "solver.rho_inf")}


@dataclass(frozen=True)
class Knob:
    key: str
    values: tuple

    @property
    def label(self) -> str:
        """Short name for tables and plots: ``dt``, ``rod.mesh.size``, ``modes``."""
        head, _, rest = self.key.partition(".")
        return rest if head in ("solver", "scene", "bodies") and rest else self.key


@dataclass
class Point:
    settings: dict                   # knob key -> value
    scene: Scene

    def label(self, knobs) -> str:
        return ", ".join(f"{k.label}={_fmt(self.settings[k.key])}" for k in knobs)


def _fmt(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


# ---------------------------------------------------------------- the grid

def _split_top(text: str) -> list:
    """Split at commas outside brackets (a value may be a list: [0, 0, 1])."""
    parts, depth, cur = [], 0, ""
    for ch in text:
        depth += ch in "[{"
        depth -= ch in "]}"
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    return parts + [cur]


def _value(token: str):
    """A TOML value (1e-4, 8, true, [0, 0, 1], "x"); a bare word is a string (explicit)."""
    try:
        return tomllib.loads(f"v = {token}")["v"]
    except tomllib.TOMLDecodeError:
        return token


def parse_vary(text: str) -> Knob:
    """``KEY=V1,V2,...`` -> Knob; values parsed as TOML values."""
    key, eq, values = text.partition("=")
    key = key.strip()
    if not eq or not key or not values.strip():
        raise InputError("--vary", text, "allowed: FIELD=V1,V2,... (a dotted scene field, e.g. solver.dt=1e-3,1e-4)")
    if any(not part for part in key.split(".")):
        raise InputError("--vary", text, "the field must be a dotted path like bodies.rod.mesh.size")
    tokens = [t.strip() for t in _split_top(values)]
    if any(not t for t in tokens):
        raise InputError(f"--vary {key}", values, "has an empty value; allowed: a comma list of values")
    vals = tuple(_value(t) for t in tokens)
    if len(set(map(repr, vals))) != len(vals):
        raise InputError(f"--vary {key}", values, "lists a value twice")
    return Knob(key, vals)


def _set(raw: dict, key: str, value, base: Scene):
    """Set dotted `key` to `value` in the scene dict `raw` (as written in the file)."""
    if key == MODES:
        flexible = [i for i, b in enumerate(base.bodies) if b["type"] == "flexible" and "rom" not in b]
        if not flexible:
            raise InputError("--vary modes", value, "the scene has no flexible body to reduce; "
                             "allowed: scenes with a flexible body (modes sets reduction.modes of each)")
        for i in flexible:
            raw["bodies"][i].setdefault("reduction", {})["modes"] = value
        return
    parts = key.split(".")
    node, i = raw, 0
    while i < len(parts) - 1:
        p = parts[i]
        if not isinstance(node, dict):
            raise InputError(f"--vary {key}", value, f"'{'.'.join(parts[:i])}' is a value, not a table")
        child = node.setdefault(p, {})
        if isinstance(child, list):                       # [[bodies]] etc.: by name, or joints by index
            sel = parts[i + 1]
            names = [c.get("name") for c in child if isinstance(c, dict)]
            if sel.isdigit() and int(sel) < len(child):
                child = child[int(sel)]
            elif sel in names:
                child = child[names.index(sel)]
            else:
                allowed = ", ".join(n for n in names if n) or f"indices 0..{len(child) - 1}"
                raise InputError(f"--vary {key}", value, f"no {p} entry '{sel}'; allowed: {allowed}")
            i += 1
        node = child
        i += 1
    if not isinstance(node, dict):
        raise InputError(f"--vary {key}", value, f"'{'.'.join(parts[:-1])}' is a value, not a table")
    node[parts[-1]] = value


def expand_grid(raw: dict, knobs: list, base_dir=None, source="<dict>") -> list:
    """Every combination of the knobs' values (the first knob varies slowest), each validated."""
    keys = [k.key for k in knobs]
    for k in keys:
        if keys.count(k) > 1:
            raise InputError("--vary", k, "is given twice; list all its values in one --vary")
    base = scene_from_dict(copy.deepcopy(raw), base_dir, source)
    points = []
    for combo in itertools.product(*(k.values for k in knobs)):
        data = copy.deepcopy(raw)
        for k, v in zip(knobs, combo):
            _set(data, k.key, v, base)
        points.append(Point(dict(zip(keys, combo)), scene_from_dict(data, base_dir, source)))
    return points


def finer_direction(key: str) -> str | None:
    """'min' or 'max': which end of a knob's values is closest to convergence; None if undefined."""
    for way, pats in FINER.items():
        if any(key == p or (p.startswith(".") and key.endswith(p)) for p in pats):
            return way
    return None


def finest_index(points: list, knobs: list) -> int:
    """The grid point with every knob at its finest value (smallest dt and mesh size, most modes...);
    a knob of one value is at it, whatever it sets."""
    want = {}
    for k in knobs:
        way = finer_direction(k.key)
        if len(k.values) == 1:
            want[k.key] = k.values[0]
            continue
        if way is None:
            raise InputError("--reference", "finest", f"--vary {k.key} has no finest value; give "
                             "--reference FILE.csv (a sensors.csv of a converged run)")
        want[k.key] = (min if way == "min" else max)(k.values)
    return next(i for i, p in enumerate(points) if p.settings == want)


# ---------------------------------------------------------------- errors

def sensor_error(t_ref, x_ref, t, x, d_ref=None, d=None) -> dict:
    """Error of a sensor track x(t) (N, 3) against a reference x_ref(t_ref), on common times: the
    samples of the coarser of the two tracks within their common time span, the finer one
    interpolated linearly onto them (no interpolation where the grids coincide). |·| is the
    Euclidean distance (m). max and rms over time, final: at the last common time; each also
    relative to the reference's excursion max_t |x_ref(t) − x_ref(t_0)|. With the elastic
    deflections d_ref and d (sensors on a flexible body): max_defl_err_m of d − d_ref, and
    max_defl_err_rel relative to the reference's deflection signal max_t |d_ref(t)| (the
    headline: the excursion is the rigid motion, which hides the elastic part)."""
    t_ref, x_ref, t, x = (np.asarray(a, dtype=float) for a in (t_ref, x_ref, t, x))
    lo, hi = max(t_ref[0], t[0]), min(t_ref[-1], t[-1])
    eps = 1e-9 * max(abs(hi), 1e-300)
    inside = lambda s: s[(s >= lo - eps) & (s <= hi + eps)]  # noqa: E731
    g_ref, g_run = inside(t_ref), inside(t)
    g = g_run if len(g_run) <= len(g_ref) else g_ref
    on = lambda s, v: np.column_stack([np.interp(g, s, v[:, c]) for c in range(3)])  # noqa: E731
    e = np.linalg.norm(on(t, x) - on(t_ref, x_ref), axis=1)
    excursion = float(np.max(np.linalg.norm(x_ref - x_ref[0], axis=1)))
    out = {"max_err_m": float(e.max()), "rms_err_m": float(np.sqrt(np.mean(e * e))), "final_err_m": float(e[-1])}
    for k in list(out):
        out[k.removesuffix("_m") + "_rel"] = out[k] / excursion if excursion > 0 else math.nan
    out["excursion_m"] = excursion
    if d_ref is not None and d is not None:
        d_ref, d = np.asarray(d_ref, dtype=float), np.asarray(d, dtype=float)
        signal = float(np.max(np.linalg.norm(d_ref, axis=1)))
        out["max_defl_err_m"] = float(np.linalg.norm(on(t, d) - on(t_ref, d_ref), axis=1).max())
        out["max_defl_err_rel"] = out["max_defl_err_m"] / signal if signal > 0 else math.nan
        out["deflection_signal_m"] = signal
    return out


def headline(rows: list) -> str:
    """The error the study ranks by: the deflection error relative to the deflection signal
    when the sensor is on a flexible body, else the world error relative to the excursion."""
    return "max_defl_err_rel" if any(np.isfinite(r.get("max_defl_err_rel", math.nan)) for r in rows) \
        else "max_err_rel"


def pareto_mask(cost, err) -> np.ndarray:
    """True where no other point is at most as costly and at most as wrong, and better in one."""
    cost, err = np.asarray(cost, dtype=float), np.asarray(err, dtype=float)
    ok = np.isfinite(cost) & np.isfinite(err)
    mask = np.zeros(len(cost), dtype=bool)
    for i in np.flatnonzero(ok):
        dominated = ok & (cost <= cost[i]) & (err <= err[i]) & ((cost < cost[i]) | (err < err[i]))
        mask[i] = not dominated.any()
    return mask


def knob_lines(rows: list, knobs: list, err_key: str = "max_err_rel", cost_key: str = "total_s") -> list:
    """Each knob on its own: the runs with every other knob at its finest value, coarse to fine,
    so that the error is that knob's own (the others' errors are those of the reference).
    Returns [{knob, value, run, total_s, error, decades_per_s}], decades_per_s = log10 of the
    error ratio to the next coarser value over the added cost (blank where undefined: the
    coarsest value, an error of 0, a failed run or no added cost). Empty when a knob has no
    finer direction."""
    ways = {k.key: finer_direction(k.key) for k in knobs}
    if None in ways.values():
        return []
    finest = {k.key: (min if ways[k.key] == "min" else max)(k.values) for k in knobs}
    out = []
    for k in knobs:
        prev = None
        for v in sorted(k.values, reverse=ways[k.key] == "min"):
            want = dict(finest, **{k.key: v})
            r = next(r for r in rows if r["settings"] == want)
            err = r.get(err_key, math.nan) if r["status"] == "ok" else math.nan
            cost = r[cost_key]
            rate = math.nan
            if prev is not None and prev[1] > 0 and err > 0 and cost > prev[0]:
                rate = math.log10(prev[1] / err) / (cost - prev[0])
            out.append({"knob": k.key, "value": v, "run": r["run"], "total_s": cost, "error": err,
                        "decades_per_s": rate})
            prev = (cost, err)
    return out


# ---------------------------------------------------------------- tables and plot

COLUMNS = ("run", "status", "preprocess_s", "reduce_s", "simulate_s", "total_s", "peak_rss_mb",
           "steps", "max_defl_err_rel", "max_defl_err_m", "max_err_m", "rms_err_m", "final_err_m", "max_err_rel",
           "rms_err_rel", "final_err_rel", "est_total_rel", "est_time_step_rel", "est_modes_rel", "est_mesh_rel",
           "est_model_form_rel", "est_over_true", "estimate_s", "reference", "pareto", "diagnosis")


def table_rows(rows: list, knobs: list) -> tuple[list, list]:
    """(header, rows of strings) of the study table: knob columns first, then COLUMNS."""
    header = ["run"] + [k.key for k in knobs] + list(COLUMNS[1:])
    out = []
    for r in rows:
        cells = [str(r["run"])] + [_fmt(r["settings"][k.key]) for k in knobs]
        for c in COLUMNS[1:]:
            v = r.get(c, "")
            if isinstance(v, bool):
                v = "yes" if v else ""
            elif isinstance(v, float):
                v = "" if math.isnan(v) else f"{v:.6g}"
            cells.append(str(v))
        out.append(cells)
    return header, out


def write_csv(path, rows: list, knobs: list):
    import csv
    header, cells = table_rows(rows, knobs)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(cells)


def markdown(rows: list, knobs: list, meta: dict, alone: list) -> str:
    """The study as Markdown: what was run and how it was counted, the table, each knob on its own."""
    show = ["run"] + [k.key for k in knobs] + ["status", "preprocess_s", "reduce_s", "simulate_s", "total_s",
                                             "peak_rss_mb", "max_defl_err_rel", "max_err_m", "max_err_rel", "pareto"]
    if any("est_total_rel" in r for r in rows):              # the runs' own estimates beside the measured error
        show[show.index("max_err_m"):show.index("max_err_m")] = ["est_total_rel", "est_over_true"]
    header, cells = table_rows(rows, knobs)
    cols = [header.index(c) for c in show]
    lines = [f"# Study of `{meta['scene']}`", ""]
    lines += [f"- {k}: {v}" for k, v in meta["about"].items()]
    lines += ["", "| " + " | ".join(show) + " |", "|" + "---|" * len(show)]
    for row in cells:
        lines.append("| " + " | ".join(row[c] for c in cols) + " |")
    failed = [r for r in rows if r["status"] != "ok"]
    if failed:
        lines += ["", "Failed runs:", ""] + [f"- run {r['run']}: {r['diagnosis']}" for r in failed]
    if alone:
        g = lambda v: "" if not np.isfinite(v) else f"{v:.3g}"  # noqa: E731
        lines += ["", f"Each knob on its own (the other knobs at their finest values; error = {headline(rows)}; "
                  "decades/s: log10 of the error ratio to the next coarser value per added second):", "",
                  "| knob | value | run | total_s | error | decades/s |", "|---|---|---|---|---|---|"]
        lines += [f"| {t['knob']} | {_fmt(t['value'])} | {t['run']} | {g(t['total_s'])} | {g(t['error'])} | "
                  f"{g(t['decades_per_s'])} |" for t in alone]
    return "\n".join(lines) + "\n"


def plot_pareto(path, rows: list, knobs: list, title: str, err_key: str = "max_err_rel"):
    """Error against total wall time, log-log; the Pareto front joined and ringed; every point
    labelled with its knob values (in knob order) and coloured by the first knob. The reference
    run is not drawn (its error is 0 by construction, and it is not a point of the front); a
    run with zero error is drawn at a floor below the smallest error; failed runs are counted in
    the title."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10.5, 6.5), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ok = [r for r in rows if r["status"] == "ok" and np.isfinite(r.get(err_key, math.nan)) and not r.get("reference")]
    cost = np.array([r["total_s"] for r in ok], dtype=float)
    err = np.array([r[err_key] for r in ok], dtype=float)
    positive = err[err > 0]
    floor = positive.min() / 3.0 if positive.size else 1e-16
    y = np.where(err > 0, err, floor)
    front = pareto_mask(cost, err)
    first = knobs[0]                                      # colour: the first knob's value
    for j, v in enumerate(first.values):
        sel = np.array([r["settings"][first.key] == v for r in ok], dtype=bool) & (err > 0)
        if sel.any():
            ax.loglog(cost[sel], y[sel], "o", color=f"C{j % 10}", ms=5, label=f"{first.label} = {_fmt(v)}")
    if front.any():
        o = np.argsort(cost[front])
        ax.loglog(cost[front][o], y[front][o], "-", color="k", lw=1.0, drawstyle="steps-post")
        ax.loglog(cost[front], y[front], "o", mfc="none", mec="k", ms=11, mew=1.2, label="Pareto front")
    n_failed = sum(r["status"] != "ok" for r in rows)
    ax.set_title(title + (f"  ({n_failed} failed run{'s' * (n_failed > 1)} not shown)" if n_failed else "")
                 + "\npoints labelled " + " / ".join(k.label for k in knobs), fontsize="medium")
    ax.set_xlabel("wall time: preprocess + reduce + simulate (s)")
    ax.set_ylabel({"max_defl_err_rel": "max deflection error / max deflection of the reference",
                   "max_err_rel": "max sensor error / sensor excursion",
                   "rms_err_rel": "RMS sensor error / sensor excursion",
                   "final_err_rel": "final sensor error / sensor excursion"}[err_key])
    ax.grid(True, which="both", alpha=0.3)
    if ok:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small")   # outside: never on a point
    else:
        ax.text(0.5, 0.5, "no run with an error to show", transform=ax.transAxes, ha="center")
    labels = ["/".join(_fmt(r["settings"][k.key]) for k in knobs) for r in ok]
    hidden = _place_labels(fig, ax, cost, y, labels, front)
    if hidden:
        ax.text(0.99, 0.01, f"{hidden} label(s) left off where they would overlap (study.md lists every run)",
                transform=ax.transAxes, ha="right", va="bottom", fontsize=7, color="0.35")
    fig.savefig(path, format="png", dpi=120)


LABEL_OFFSETS = ((4, 3), (4, -9), (-4, 3), (-4, -9), (0, 8), (0, -13), (8, -3), (-8, -3))   # points; right, left


def _place_labels(fig, ax, x, y, labels: list, front) -> int:
    """Label the points, the Pareto front first and then by cost, each at the first of
    LABEL_OFFSETS where it stays inside the axes and overlaps no label placed before it (greedy);
    returns how many found no place and were left off."""
    fig.canvas.draw()                              # fixes the layout and the axes' limits
    renderer = fig.canvas.get_renderer()
    frame = ax.get_window_extent(renderer)
    placed, hidden = [], 0
    for i in sorted(range(len(labels)), key=lambda i: (not front[i], x[i])):
        for dx, dy in LABEL_OFFSETS:
            a = ax.annotate(labels[i], (x[i], y[i]), textcoords="offset points", xytext=(dx, dy),
                            ha="left" if dx >= 0 else "right", fontsize=7 if front[i] else 6)
            box = a.get_window_extent(renderer)
            inside = frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0 and box.y1 <= frame.y1
            if inside and not any(box.overlaps(b) for b in placed):
                placed.append(box)
                break
            a.remove()
        else:
            hidden += 1
    return hidden
