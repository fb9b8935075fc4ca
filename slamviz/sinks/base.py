"""What a sink is: the base class every sink extends, and the outcome a run hands them at its end."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # nothing at run time: the signal handling imports this before numpy
    from slamviz.core.evaluation import LandmarkErrors
    from slamviz.core.records import Dataset
    from slamviz.core.steps import Innovation, State, Step


@dataclass(frozen=True, eq=False)
class Outcome:
    """How a run ended: ``completed`` (every record applied, not stopped nor failed), the state
    after the last step applied (None when none was) and the final landmarks against the dataset's
    truth (None without truth, or when the run did not complete)."""

    completed: bool
    state: State | None
    errors: LandmarkErrors | None


class Sink:
    """What consumes a run's step results; each method does nothing unless a sink overrides it. A
    sink never changes the filter: it reads the state views it is handed while it handles a step."""

    def start(self, dataset: Dataset) -> None:
        """Before the first step: what is known of the run up front."""

    def step(self, index: int, step: Step, state: State, last: bool) -> None:
        """Step ``index`` (0 = initialisation) has been applied; ``state`` holds its result."""

    def substep(self, innovations: tuple[Innovation, ...], state: State) -> None:
        """One correction inside an update (each landmark's in sequential mode) has been applied."""

    def finish(self, outcome: Outcome) -> None:
        """After the last step, or when the run stopped or failed (``outcome`` says which)."""
