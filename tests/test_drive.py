"""The one run loop: every sink finishes with the run's outcome, whatever raised; a sink is a
subclass overriding what it needs; eval runs through it."""

from __future__ import annotations

import pytest
from conftest import BUNDLED_DATA, BUNDLED_TRUTH

from slamviz.core.filters import filter_for
from slamviz.dataset import load
from slamviz.sinks import Outcome, Sink, drive, filter_pairs, run_filter


class Noting(Sink):
    """Counts steps and keeps the outcome it was finished with."""

    def __init__(self) -> None:
        self.steps, self.outcome = 0, None

    def step(self, index, step, state, last) -> None:
        self.steps += 1

    def finish(self, outcome: Outcome) -> None:
        self.outcome = outcome


class Failing(Sink):
    def __init__(self, at_step: int | None = None) -> None:
        self.at_step = at_step

    def step(self, index, step, state, last) -> None:
        if index == self.at_step:
            raise RuntimeError("a sink's step failed")

    def finish(self, outcome: Outcome) -> None:
        raise ValueError("a sink's finish failed")


def test_a_completed_run_hands_every_sink_its_errors_against_the_truth():
    data = load(BUNDLED_DATA, str(BUNDLED_TRUTH))
    first, second = Noting(), Noting()
    errors = run_filter(filter_for(data), data, [first, second])
    for sink in (first, second):
        assert sink.steps == len(data.records) + 1
        assert sink.outcome.completed and sink.outcome.errors is errors and sink.outcome.state is not None
    assert len(errors.ids) == data.k


def test_a_sink_whose_finish_raises_does_not_keep_the_others_from_finishing():
    data = load(BUNDLED_DATA, str(BUNDLED_TRUTH))
    before, after = Noting(), Noting()
    with pytest.raises(ValueError, match="finish failed"):
        run_filter(filter_for(data), data, [before, Failing(), after])
    assert before.outcome.completed and after.outcome.completed


def test_a_run_that_fails_says_so_and_its_own_error_wins():
    data = load(BUNDLED_DATA, str(BUNDLED_TRUTH))
    noting = Noting()
    with pytest.raises(RuntimeError, match="step failed"):
        run_filter(filter_for(data), data, [noting, Failing(at_step=5)])
    assert not noting.outcome.completed and noting.outcome.errors is None
    assert noting.steps == 6 and noting.outcome.state is not None


def test_a_run_stopped_before_its_first_step_finishes_with_no_state():
    data = load(BUNDLED_DATA)
    noting = Noting()

    def stopped():
        raise KeyboardInterrupt
        yield  # a generator that stops before its first pair

    with pytest.raises(KeyboardInterrupt):
        drive(stopped(), data, [noting])
    assert not noting.outcome.completed and noting.outcome.state is None and noting.steps == 0


def test_the_base_sink_does_nothing_so_a_sink_overrides_only_what_it_needs():
    data = load(BUNDLED_DATA)
    engine = filter_for(data)
    assert drive(filter_pairs(engine, data, [Sink()]), data, [Sink()]) is None  # no truth: no errors


def test_capabilities_are_found_behind_layers_and_nothing_is_forwarded_implicitly(tmp_path):
    """Each capability protocol names what its filter really has (a renamed attribute fails here),
    ``capability`` finds it behind any layers, and a layer forwards nothing it does not define."""
    from slamviz.core.filters import (
        Associates, FilterConfig, Forgetful, Forgets, Forgetting, Regional, Scoped, Settles, capability,
    )
    from slamviz.core.filters.associating import Associating
    from slamviz.core.filters.compressed import CompressedEkf
    from slamviz.core.association import AssociationConfig
    from slamviz.dataset.simulate import Scenario, Sensor

    data = Scenario("random", landmarks=20, steps=10, sensor=Sensor(max_range=12.0)).run().dataset()
    bounded = filter_for(data, FilterConfig(form="compressed", forgetting=Forgetting(beyond=50.0)))
    assert isinstance(bounded, Forgetful) and isinstance(bounded.engine, CompressedEkf)
    for kind in (Regional, Settles, Scoped):
        assert capability(bounded, kind) is bounded.engine
    assert capability(bounded, Forgets) is bounded and capability(bounded, Associates) is None
    with pytest.raises(AttributeError):
        bounded.updates  # the compressed form's, not the layer's: no __getattr__ forwarding
    associating = filter_for(data, FilterConfig(association=AssociationConfig(method="nn")))
    assert isinstance(associating, Associating) and capability(associating, Associates) is associating
    assert capability(associating, Regional) is None and capability(associating, Settles) is None
