"""Test doubles: cheap, deterministic stand-ins for the solver, for tests and benchmarks.

:class:`StandInOutcomes` has the signature of a real sweep point function
(like :class:`woundflow.sweeps.outcomes.ClosureOutcomes`: a dict of parameters in, a dict of outcomes out) and is
importable by worker processes and Dask workers, so the sweep engine, its store and its
executors can be tested (resumption, killed workers, failures) without running the model.
It is not a model of anything: never use it for results.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import asdict, dataclass

from woundflow.errors import SolverError

__all__ = ["StandInOutcomes"]


@dataclass(frozen=True)
class StandInOutcomes:
    """An analytic fake of the closure sweep, with optional delay, failures and crashes.

    closure_time = 20 / (gamma (1 + 10 beta)) * (1 + eta / 200) / 100 (h) and
    onset_time = closure_time * (0.5 + k_h / 4) + sin(zeta) (h), onset_ratio =
    onset_time / closure_time: smooth in every parameter, exactly reproducible.

    Attributes:
        delay: Seconds slept per point (to make a sweep last long enough to kill it).
        fail_beta: Points with this beta raise :class:`SolverError`.
        crash_beta: Points with this beta kill their worker process (``os._exit``).
    """

    delay: float = 0.0
    fail_beta: float | None = None
    crash_beta: float | None = None

    def __call__(self, params: dict[str, float]) -> dict[str, float]:
        beta, gamma = params["beta"], params["gamma"]
        if self.delay:
            time.sleep(self.delay)
        if self.crash_beta is not None and beta == self.crash_beta:
            os._exit(13)
        if self.fail_beta is not None and beta == self.fail_beta:
            raise SolverError(f"stand-in solver failure at beta={beta:g}")
        closure = 20.0 / (gamma * (1.0 + 10.0 * beta)) * (1.0 + params["eta"] / 200.0) / 100.0
        onset = closure * (0.5 + params["k_h"] / 4.0) + math.sin(params["zeta"])
        return {"closure_time": closure, "onset_time": onset, "onset_ratio": onset / closure}

    def spec(self) -> dict:
        """Options the outcomes depend on."""
        return asdict(self)
