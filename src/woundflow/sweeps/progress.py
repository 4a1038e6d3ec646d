"""Progress bar of a sweep: points done, failed, rate and time left (tqdm, on stderr)."""

from __future__ import annotations

import sys

__all__ = ["SweepProgress"]


class SweepProgress:
    """A progress bar counting finished points, with the number failed and the ETA.

    Args:
        total: Number of points in the sweep.
        already: Points already in the store (shown as done from the start; the time
            left is estimated from the rate of this run only).
        enabled: False for no output at all.
        description: Label on the left of the bar.
    """

    def __init__(
        self, total: int, already: int = 0, failed: int = 0, enabled: bool = True, description: str = "sweep"
    ) -> None:
        self.failed = failed
        self._bar = None
        if enabled:
            from tqdm.auto import tqdm

            tqdm.monitor_interval = 0  # no monitor thread: the local executor forks workers
            self._bar = tqdm(
                total=total,
                initial=already,
                desc=description,
                unit="pt",
                file=sys.stderr,
                dynamic_ncols=True,
                smoothing=0.05,
                bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} "
                "[{elapsed}<{remaining}, {rate_fmt}{postfix}]",
            )
            self._bar.set_postfix_str(f"failed={failed}", refresh=False)

    def update(self, done: int, failed: int) -> None:
        """Count ``done`` more finished points, ``failed`` of them failed."""
        self.failed += failed
        if self._bar is not None:
            self._bar.set_postfix_str(f"failed={self.failed}", refresh=False)
            self._bar.update(done)

    def close(self) -> None:
        """Finish the bar."""
        if self._bar is not None:
            self._bar.close()
