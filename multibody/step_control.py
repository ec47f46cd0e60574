"""Step-size control of generalised-α on the sensors' elastic deflections.

Local error. With a the algorithmic acceleration, ẍ at t_n + (α_m − α_f) h to second order
(Arnold & Brüls 2007, section 3), so a_{n+1} − a_n = h x⃛ + O(h²). Subtracting the Taylor series
x(t_n + h) = x_n + h ẋ_n + ½ h² ẍ_n + ⅙ h³ x⃛ from the position update leaves

  e_{n+1} = (β − 1/6 + ½ (α_m − α_f)) h³ x⃛,

Zienkiewicz & Xie's estimator (Earthquake Eng. Struct. Dyn. 20 (1991)) for Newmark (α_m = α_f = 0)
with the shift of a. x⃛ is taken over two steps, (a_{n+1} − a_{n−1}) / (h_{n+1} + h_n): a carries
an alternating parasitic root of its recursion, (−α_m / (1 − α_m))ⁿ, which a change of h excites
and a one-step difference would take for error. At a sensor on a flexible body it is Φ_t e_q, m.

Control. Error per unit step: the step is accepted when |Φ_t e_q| ≤ τ S h / T at every flexible
sensor (T the run's end time), so that the local errors sum to at most τ S over the run. S is
the sensor's deflection signal: the largest |d| so far, or the quasi-static deflection under the
body's present elastic load, |Φ_t (q + K⁻¹ M q̈)| (from M q̈ + K q = f_q), if larger; so the
first steps of a body loaded at rest are measured against the deflection the load will cause,
not against the little the body has moved.

Step sizes. Steps that change from one step to the next pump the parasitic root and with it
the energy (bench/RESULTS.md, "Step-size control against fixed steps"): h is held for HOLD
accepted steps, then changed by Gustafsson's PI controller (ACM TOMS 20 (1994)) within
[1/GROW, GROW]. A rejected step is taken again from the same state, shorter by
(SAFETY / ratio)^½ within [SHRINK, 0.9]. Steps stay within [h_min, h_max]; one at h_min is
accepted whatever its error, and counted.
"""
from __future__ import annotations

import numpy as np

SAFETY, SHRINK, GROW, HOLD = 0.8, 0.2, 1.25, 4
MIN_FRACTION = 0.1               # h_min = this × the first step
MAX_FRACTION = 0.01              # h_max = this × t_end unless solver.dt_max: at least 100 steps a run


def local_error_factor(am: float, af: float, beta: float) -> float:
    """c of e = c h² (a_{n+1} − a_n) (module docstring)."""
    return beta - 1.0 / 6.0 + 0.5 * (am - af)


class StepSizes:
    """The step sizes of the module docstring: `h` the next step; `after(ratio)` takes the error
    ratio of the step just tried and says whether it stands."""

    def __init__(self, h: float, h_min: float, h_max: float):
        self.h, self.h_min, self.h_max = h, h_min, h_max
        self.before, self.held = 1.0, 0              # the last accepted ratio; steps since h changed
        self.rejected = self.forced = 0

    def after(self, ratio: float) -> bool:
        h = self.h
        if ratio > 1.0 and h > self.h_min:           # taken again: shorter, by the error alone
            cut = max(SHRINK, min(0.9, (SAFETY / ratio) ** 0.5)) if ratio < np.inf else SHRINK
            self.h, self.held = max(self.h_min, h * cut), 0
            self.rejected += 1
            return False
        self.forced += ratio > 1.0
        self.held += 1
        if self.held >= HOLD:                        # PI (Gustafsson) for a ratio ∝ h²
            r, r0 = max(ratio, 1e-6), max(self.before, 1e-6)
            change = min(GROW, max(1.0 / GROW, (SAFETY / r) ** (0.3 / 2) * (r0 / r) ** (0.4 / 2)))
            self.h, self.held = min(self.h_max, max(self.h_min, h * change)), 0
        self.before = ratio
        return True


class DeflectionErrorControl:
    """The per-step test of the module docstring. `sensors`: (modal slice of x, Φ_t (k, m), the
    body's modal K and M (m, m)) per flexible sensor."""

    def __init__(self, sensors: list, c: float, tolerance: float, t_end: float):
        self.before = self.last = None               # (a, h) of the steps one back and just taken
        self.rows = [(sl, Phi, Phi @ np.linalg.solve(K, M)) for sl, Phi, K, M in sensors]
        self.c, self.tolerance, self.t_end = abs(c), tolerance, t_end
        self.signal = np.zeros(len(self.rows))       # max |d| so far per sensor

    def ratio(self, h: float, x, a1) -> float:
        """max over sensors of |Φ_t e_q| / (τ S h / T) for a step h ending at (x, a1); inf where a
        sensor has no deflection signal yet and the error is not zero."""
        a0, h0 = self.before[0], self.last[1]        # a_{n−1}, h_n: the jerk over two steps
        jerk = (a1 - a0) / (h + h0)
        worst = 0.0
        for k, (sl, Phi, G) in enumerate(self.rows):
            e = self.c * h ** 3 * float(np.linalg.norm(Phi @ jerk[sl]))
            S = max(self.signal[k], float(np.linalg.norm(Phi @ x[sl] + G @ a1[sl])))
            bound = self.tolerance * S * h / self.t_end
            worst = max(worst, e / bound if bound > 0 else (np.inf if e > 0 else 0.0))
        return worst

    def start(self, a):
        """The state the first step starts from."""
        self.before, self.last = (a, 0.0), (a, 0.0)

    def accept(self, h: float, x, a):
        """Take the accepted step h to (x, a): its deflections into the signals."""
        self.before, self.last = self.last, (a, h)
        for k, (sl, Phi, _) in enumerate(self.rows):
            self.signal[k] = max(self.signal[k], float(np.linalg.norm(Phi @ x[sl])))
