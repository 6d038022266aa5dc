"""What a part of the validation report hands to the report writer: figures, tables and checks.

Each part is a module of this package with ``KEY``, ``TITLE`` and ``run(preset, workdir) -> Section``. A part
computes nothing physical itself: it calls salt_core and yade_scenes, takes statistics and draws. The report writer
(:mod:`comparisons.report`) runs the parts one by one, so a part that raises loses nothing the others computed.
"""

from __future__ import annotations

import io
import time
import zlib
from dataclasses import dataclass, field

import numpy as np

from .stats import VERDICTS


@dataclass(frozen=True)
class Preset:
    """How big the report's runs are. ``name``: ``tiny`` (tests), ``quick`` (the default, minutes), ``full``."""
    name: str = "quick"
    seed: int = 20261212
    processes: int = 2
    config: object = None   # comparisons.config.ReportConfig: the DEM parts' sizes and numerics over the preset's

    def __post_init__(self):
        if self.name not in PRESET_NAMES:
            raise ValueError(f"`preset` must be one of {', '.join(PRESET_NAMES)} (got {self.name!r})")
        if not (isinstance(self.processes, int) and self.processes >= 1):
            raise ValueError(f"`processes` must be an integer >= 1 (got {self.processes!r})")

    def pick(self, *, tiny, quick, full):
        """The value for this preset's size."""
        return {"tiny": tiny, "quick": quick, "full": full}[self.name]

    def overrides(self, table: str) -> dict:
        """The config's settings of ``table`` ("dem", "sticking"), empty without a config."""
        return dict(getattr(self.config, table, {}) or {})

    def seed_sequence(self, key: str) -> np.random.SeedSequence:
        """One independent, reproducible stream per report part (does not depend on which parts run)."""
        return part_seed_sequence(self.seed, key)

    def rng(self, key: str) -> np.random.Generator:
        return np.random.default_rng(self.seed_sequence(key))


PRESET_NAMES = ("tiny", "quick", "full")


def part_seed_sequence(seed: int, key: str) -> np.random.SeedSequence:
    """The stream of report part ``key`` under the report's root ``seed`` (:meth:`Preset.seed_sequence`)."""
    return np.random.SeedSequence([seed, zlib.crc32(key.encode())])


@dataclass
class Check:
    """One statement of the report: ``value`` measured against ``tolerance`` (both as text with units).

    ``passed`` is True (pass), False (fail) or None: undecided, the sample cannot tell; ``needed`` is then the number
    of entries that would decide it if the observed proportion or spread held (None: no sample size would)."""
    name: str
    value: str
    tolerance: str
    passed: bool | None
    detail: str = ""
    needed: int | None = None

    def __post_init__(self):
        if self.passed is not None:
            self.passed = bool(self.passed)

    @property
    def verdict(self) -> str:
        """"pass", "fail" or "undecided"."""
        return VERDICTS[self.passed]


@dataclass
class Figure:
    """A figure as PNG bytes (see :func:`figure_png`) with its caption."""
    title: str
    png: bytes
    caption: str = ""


@dataclass
class Table:
    title: str
    columns: list
    rows: list            # list of lists of str/float/int
    caption: str = ""


@dataclass
class Section:
    """The output of one report part."""
    key: str
    title: str
    summary: str = ""                                   # a paragraph: what was run and what it shows
    figures: list = field(default_factory=list)
    tables: list = field(default_factory=list)
    checks: list = field(default_factory=list)
    parameters: dict = field(default_factory=dict)      # name -> value (with units in the name or value)
    seeds: dict = field(default_factory=dict)           # what -> entropy / seed
    timings: dict = field(default_factory=dict)         # what -> wall seconds
    error: str = ""                                     # set by the report writer when the part raised

    @property
    def passed(self) -> bool:
        """Every check passed (none failed, none undecided) and the part did not raise."""
        return not self.error and all(c.passed is True for c in self.checks)

    @property
    def failed(self) -> bool:
        """The part raised, or some check failed."""
        return bool(self.error) or any(c.passed is False for c in self.checks)


def checks_text(n_passed: int, n_checks: int, n_undecided: int, noun: str = "checks") -> str:
    """"3 of 4 checks passed" and, when some are, ", 1 undecided" (``noun`` "": "3 of 4 passed")."""
    return (f"{n_passed} of {n_checks}{' ' + noun if noun else ''} passed"
            + (f", {n_undecided} undecided" if n_undecided else ""))


def needed_clause(check: Check) -> str:
    """How many entries would decide an undecided check ("" for a decided one)."""
    if check.passed is not None:
        return ""
    if check.needed is None:
        return "no sample size would decide it at the observed values"
    return f"about {check.needed} entries would decide it at the observed proportion or spread"


def needed_text(check: Check) -> str:
    """The check's detail and, when undecided, how many entries would decide it."""
    if check.passed is not None:
        return check.detail
    more = f"undecided: {needed_clause(check)}"
    return f"{check.detail}; {more}" if check.detail else more


def figure_png(fig, dpi: int = 110) -> bytes:
    """Render a matplotlib figure to PNG bytes and close it."""
    import matplotlib.pyplot as plt
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


class Timer:
    """``with Timer(section.timings, "what"):`` records the wall seconds of the block."""

    def __init__(self, store: dict, key: str):
        self.store, self.key = store, key

    def __enter__(self):
        self.t0 = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.store[self.key] = time.perf_counter() - self.t0
        return False
