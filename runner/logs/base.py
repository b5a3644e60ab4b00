"""The interface every execution logger implements (MCAP, Rerun, ...).

The runner calls ``open`` once, ``step`` after every control step, ``event`` when
something notable happens, and ``close`` with the episode record (also after a
failure). A logger must stream: memory may not grow with the episode's length
beyond a bounded buffer.
"""

from __future__ import annotations

from typing import Protocol

from skillmotion_runner.records import EpisodeHeader, EpisodeRecord, Event, StepRecord


class EpisodeLogger(Protocol):
    def open(self, header: EpisodeHeader) -> None: ...

    def step(self, record: StepRecord) -> None: ...

    def event(self, event: Event) -> None: ...

    def close(self, record: EpisodeRecord) -> None: ...
