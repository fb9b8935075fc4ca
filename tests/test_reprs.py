"""Short reprs: a notebook cell's value says what it is in one line, whatever the data's size
(the dataclasses' own printed every record: 3,041 characters for the course data, 298,226 for
Victoria Park)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import BUNDLED_DATA, BUNDLED_TRUTH

import slamviz
from slamviz.core.association import AssociationConfig
from slamviz.core.filters import FilterConfig, Forgetting, Region
from slamviz.core.records import Measurement
from slamviz.studies.sweep import Run, RunResult

BOUND = 200  # characters: a line a notebook shows whole


@pytest.fixture(scope="module")
def course():
    return slamviz.load(BUNDLED_DATA, truth=str(BUNDLED_TRUTH))


@pytest.fixture(scope="module")
def finished(course):
    """The course filter after its whole run, with the step results."""
    ekf = slamviz.filter_for(course)
    return ekf, list(slamviz.run(course, ekf))


def test_the_course_dataset_says_its_counts_in_one_short_line(course):
    text = repr(course)
    assert len(text) < BOUND, text
    assert text == ("Dataset('data/data.txt', format='course', records=58, controls=29, measurements=29, "
                    "landmarks=6, truth=Truth(landmarks=6))".replace("data/data.txt", course.path))


def test_victoria_park_is_as_short_as_the_course():
    pytest.importorskip("gtsam")
    data = slamviz.load("victoria-park")
    text = repr(data)
    assert len(text) < BOUND, text
    for fact in ("victoria_park.txt'", "format='isam'", "model='relative-pose'", "records=10299", "landmarks=151",
                 "truth=None"):
        assert fact in text, text
    assert len(repr(slamviz.filter_for(data))) < BOUND


def test_a_long_path_keeps_its_file_name(course):
    text = repr(dataclasses.replace(course, path="/a" * 200 + "/data.txt"))
    assert len(text) < BOUND and "/data.txt'" in text and "'..." in text


def test_the_filter_says_its_map_pose_models_and_settings(course, finished):
    assert repr(slamviz.filter_for(course)) == (
        "EkfSlam(landmarks=0, state=3, pose=(0, 0, 0), models=DriveTurn+RangeBearing, config=FilterConfig())")
    ekf, _ = finished
    text = repr(ekf)
    assert text.startswith("EkfSlam(landmarks=6, state=15, pose=(4.705, 1.568, -0.4039), ") and len(text) < BOUND


def test_the_other_filter_forms_say_what_they_add(course):
    compressed = slamviz.filter_for(course, FilterConfig(form="compressed"))
    list(slamviz.run(course, compressed))
    assert "CompressedEkf(landmarks=6, " in repr(compressed) and "region=(A 6, B 0)" in repr(compressed)
    assert "global_updates=" in repr(compressed) and "config=FilterConfig(form='compressed')" in repr(compressed)
    layered = slamviz.filter_for(course, FilterConfig(association=AssociationConfig("nn"), forgetting=Forgetting(most=4)))
    list(slamviz.run(course, layered))
    text = repr(layered)
    assert text.startswith("Forgetful(Associating(EkfSlam(landmarks=") and "tentative=" in text and "forgotten=" in text


def test_a_delayed_initialiser_s_waiting_landmarks_are_said():
    from slamviz.dataset.simulate import Scenario, Sensor

    sim = Scenario("course", sensor=Sensor(bearing_only=True), seed=1).run()
    data = sim.dataset("bearing-only")
    engine = slamviz.filter_for(data)
    engine.initialise(data.first)  # one bearing places nothing
    assert "landmarks=0, waiting=6, state=3" in repr(engine)


def test_settings_show_only_what_differs_from_their_defaults_and_evaluate_back():
    config = FilterConfig(sigmas=slamviz.Sigmas(sigma_r=0.8), update="batch", association=AssociationConfig("jcbb"),
                          region=Region(radius=30.0), forgetting=Forgetting(beyond=40.0))
    assert repr(FilterConfig()) == "FilterConfig()" and repr(slamviz.Sigmas()) == "Sigmas()"
    assert repr(config) == ("FilterConfig(sigmas=Sigmas(sigma_r=0.8), update='batch', "
                            "association=AssociationConfig(method='jcbb'), region=Region(radius=30.0), "
                            "forgetting=Forgetting(beyond=40.0))")
    namespace = {"FilterConfig": FilterConfig, "Sigmas": slamviz.Sigmas, "AssociationConfig": AssociationConfig,
                 "Region": Region, "Forgetting": Forgetting}
    assert eval(repr(config), namespace) == config


def test_step_results_say_the_record_and_the_pose_not_the_arrays(finished):
    _, steps = finished
    init, predict, update = steps[:3]
    assert repr(init) == ("InitStep(record=Measurement(landmark_ids=(0, 1, 2, 3, 4, 5), line=1), "
                          "landmarks=(0, 1, 2, 3, 4, 5), pose=(0, 0, 0))")
    assert repr(predict) == "PredictStep(record=Control(d=3.0, alpha=0.0, line=2), pose=(0, 0, 0) -> (3, 0, 0))"
    assert repr(update).startswith("UpdateStep(record=Measurement(landmark_ids=(0, 1, 2, 3, 4, 5), line=3), "
                                   "corrected=6, nis=5.68, dof=12, initialised=(), pose=(3, 0, 0) -> (2.897, ")
    assert max(len(repr(s)) for s in steps) < BOUND
    assert repr(update.posterior).startswith("PoseBelief(mean=(2.897, -0.02996, 0.0267), sd=(0.1256, ")


def test_a_measurement_of_many_landmarks_cuts_its_ids():
    many = Measurement(tuple(range(200)), np.zeros((200, 2)), 1)
    assert repr(many) == "Measurement(landmark_ids=(0, 1, 2, 3, 4, 5, ..., 199: 200 ids), line=1)"
    assert repr(Measurement(None, np.zeros((7, 2)), 3)) == "Measurement(scan of 7 returns, line=3)"


def test_results_say_their_means(course, finished):
    ekf, steps = finished
    errors = slamviz.landmark_errors(ekf, course.truth)
    assert repr(errors) == "LandmarkErrors(landmarks=6, mean_euclidean=0.2222, mean_mahalanobis=0.807)"
    assert repr(ekf.snapshot()) == "StateSnapshot(landmarks=6, state=15, pose=(4.705, 1.568, -0.4039))"
    result = RunResult(Run("sigma_r=0.8", "sigma_r", 0.8), [(s, ekf.snapshot()) for s in steps], errors)
    assert repr(result) == "RunResult('sigma_r=0.8', steps=59, mean_euclidean=0.2222, mean_mahalanobis=0.807)"


def test_equality_is_unchanged():
    assert FilterConfig(update="batch") == FilterConfig(update="batch") != FilterConfig()
    assert slamviz.Sigmas(0.1) == slamviz.Sigmas(0.1) and hash(slamviz.Sigmas(0.1)) == hash(slamviz.Sigmas(0.1))
