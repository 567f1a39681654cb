"""The live status of a recording on the terminal: one line per device, redrawn about twice a
second with rich, nothing at all when stderr is not a terminal (a log file gets run.json instead)."""
from __future__ import annotations

import sys


class StatusBoard:
    """``update(elapsed_s, duration_s, rows)``: rows of (device, rate Hz, expected Hz, rows, gaps,
    rejected, last value)."""

    def __init__(self, enabled: bool, file=None):
        self.enabled = enabled
        self.live = None
        if enabled:
            from rich.console import Console
            from rich.live import Live
            self.console = Console(file=file or sys.stderr, highlight=False)
            self.live = Live(console=self.console, refresh_per_second=2, transient=False)
            self.live.start()

    @staticmethod
    def table(elapsed_s, duration_s, rows):
        from rich.table import Table
        total = f" of {duration_s:.0f} s" if duration_s else " (Ctrl-C ends)"
        t = Table(title=f"recording {elapsed_s:.1f} s{total}", title_justify="left", box=None, pad_edge=False)
        for name, just in (("device", "left"), ("rate Hz", "right"), ("expected Hz", "right"), ("rows", "right"),
                           ("gaps", "right"), ("rejected", "right"), ("last", "left")):
            t.add_column(name, justify=just)
        for dev, rate, exp, n, gaps, rej, last in rows:
            style = "red" if exp and rate < 0.75 * exp else None
            t.add_row(dev, f"{rate:.1f}", "—" if not exp else f"{exp:g}", str(n), str(gaps), str(rej), last,
                      style=style)
        return t

    def update(self, elapsed_s, duration_s, rows) -> None:
        if self.live is not None:
            self.live.update(self.table(elapsed_s, duration_s, rows))

    def stop(self) -> None:
        if self.live is not None:
            self.live.stop()
            self.live = None
