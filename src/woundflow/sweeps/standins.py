"""Cheap, deterministic stand-in point functions for testing and benchmarking the engine.

They have the signature of a real point function (dict of parameters in, dict of
outcomes out) and are importable by worker processes and Dask workers.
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

    closure_time = 20 / (gamma (1 + 10 beta)) * (1 + eta / 200) (h) and
    onset_time = closure_time * (0.5 + k_h / 4): smooth, exactly reproducible.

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
