"""The filter's problem as gtsam factors, written one record at a time, for the batch optimum
(``batch``) and the smoother (``smoother``) alike. Needs the optional gtsam package.

Every pose x_k and landmark l_j is a variable; the factors are the filter's densities exactly:

- the prior: e = (p_0 - p_bar) with its heading wrapped, in the world frame, with the filter's
  initial sigmas (gtsam's ``PriorFactorPose2`` whitens Logmap(p_bar^-1 p_0) instead, in the
  pose's own frame: the same only when theta_bar = 0, and then to first order);
- a control u = (d, alpha): e = Rot(theta_k)^T (x_k+1 - motion(x_k, u)), heading wrapped, with
  (sigma_x, sigma_y, sigma_alpha): the course's x_k+1 = motion(x_k, u) + Rot(theta_k) w,
  w ~ N(0, R) (docs/model.md "Motion"). A ``BetweenFactorPose2`` on (d, 0, alpha) is this only to
  first order: it whitens Pose2's Logmap of the error, in the frame after the turn;
- an odometry delta (iSAM, g2o): ``BetweenFactorPose2`` with the record's covariance;
- a sighting with the model's own noise Q: (beta, r) ``BearingRangeFactor2D``, beta
  ``BearingFactor2D``, r ``RangeFactor2D``, a robot-frame point gtsam_unstable's ``DeltaFactor``.

A new pose's first guess composes its control with the latest estimate of the pose before; a
landmark one sighting fixes starts where that sighting puts it, one that needs several (range-only,
bearing-only) once the model's ``guess`` finds it from its sightings so far, its factors added then.
"""

from __future__ import annotations

import re
from collections.abc import Callable

import numpy as np

from slamviz.core.models import family_of
from slamviz.core.models.course import motion, rotation
from slamviz.core.models.delayed import Guessing
from slamviz.core.models.protocols import Invertible
from slamviz.core.numerics import Matrix, Pose, Vector, wrap
from slamviz.core.records import Control, Dataset, Measurement, Record
from slamviz.core.models.sigmas import Sigmas
from slamviz.dataset.named import EXTRA
from slamviz.errors import SlamvizError


def import_gtsam():
    """(gtsam, gtsam_unstable), or a one-line ``SlamvizError`` saying how to install them."""
    try:
        import gtsam
        import gtsam_unstable
    except ModuleNotFoundError:  # not ImportError: a Ctrl-C during gtsam's own initialisation becomes one
        raise SlamvizError(
            f"the batch solution and the smoother need the optional gtsam package (Python >= 3.11); install it with: {EXTRA}"
        ) from None
    return gtsam, gtsam_unstable


def gtsam_said(exc: RuntimeError) -> str:
    """gtsam's error message in a few words: its first sentence, the variable it names as
    gtsam's symbol (x14, l6), not its key number."""
    text = " ".join(str(exc).split())
    symbol = re.search(r"\(Symbol: (\w+)\)", text)
    if "Indeterminate linear system" in text:
        return (f"an indeterminate linear system near {symbol.group(1) if symbol else 'a variable'} "
                "(a variable the factors barely determine, or noise sigmas too far apart to solve)")
    return text.split(". ")[0] or type(exc).__name__


def prior_error(mean: Pose, pose: Pose) -> tuple[Vector, Matrix]:
    """(e, de/dv): e = p - p_bar, heading wrapped; v is gtsam's Pose2 tangent, p (+) v =
    (t + Rot(theta) v_t, theta + v_theta) to first order, so de/dv = blockdiag(Rot(theta), 1)."""
    e = np.asarray(pose, dtype=np.float64) - mean
    e[2] = wrap(e[2])
    return e, rotation(pose[2])


def control_error(pose: Pose, moved: Pose, d: float, alpha: float) -> tuple[Vector, Matrix, Matrix]:
    """(e, de/dv_k, de/dv_k+1) for e = Rot(theta_k)^T (x_k+1 - motion(x_k, (d, alpha))), heading
    wrapped (docs/model.md "Motion"; the tangents v as in ``prior_error``)."""
    pose, moved = np.asarray(pose, dtype=np.float64), np.asarray(moved, dtype=np.float64)
    delta = moved - motion(pose, d, alpha)
    delta[2] = wrap(delta[2])
    e = rotation(pose[2]).T @ delta
    H_pose = np.array([[-1.0, 0.0, e[1]], [0.0, -1.0, -e[0] - d], [0.0, 0.0, -1.0]])
    return e, H_pose, rotation(moved[2] - pose[2])


class Factors:
    """``dataset``'s records as factors and first guesses, for a filter with ``sigmas`` and the
    prior (``initial_pose``, ``initial_pose_sigmas``): ``start()`` gives the prior, then
    ``add(record, pose_at)`` each record's new factors and new variables' guesses, where
    ``pose_at(key)`` is the latest estimate of a pose (a ``gtsam.Pose2``)."""

    def __init__(self, dataset: Dataset, sigmas: Sigmas, initial_pose: tuple[float, float, float],
                 initial_pose_sigmas: tuple[float, float, float]) -> None:
        self.gtsam, self.unstable = import_gtsam()
        self.measurement = family_of(dataset).make(sigmas).measurement
        self.R = sigmas.R
        self.initial_pose = np.array(initial_pose, dtype=np.float64)
        self.initial_pose_sigmas = np.array(initial_pose_sigmas, dtype=np.float64)
        self.k = 0  # the latest pose
        self.placed: set[int] = set()  # landmarks with a variable
        self.waiting: dict[int, list[tuple[int, Vector, object]]] = {}  # the others' (pose, z, noise)
        self._sighting = _sighting_factor(self.gtsam, self.unstable, self.measurement)

    def X(self, k: int) -> int:
        return self.gtsam.symbol("x", k)

    def L(self, j: int) -> int:
        return self.gtsam.symbol("l", j)

    def read(self, values) -> tuple[Matrix, dict[int, Vector]]:
        """(every pose (k + 1, 3), each placed landmark by id) from gtsam ``values``."""
        poses = np.array([pose_vector(values.atPose2(self.X(k))) for k in range(self.k + 1)])
        return poses, {j: np.asarray(values.atPoint2(self.L(j)), dtype=np.float64) for j in sorted(self.placed)}

    def start(self):
        """(graph, values): the prior on x_0 and x_0's guess, the prior's mean."""
        gtsam = self.gtsam
        graph, values = gtsam.NonlinearFactorGraph(), gtsam.Values()
        mean = self.initial_pose

        def error(factor, v, H):
            e, H_pose = prior_error(mean, pose_vector(v.atPose2(factor.keys()[0])))
            if H is not None:
                H[0] = H_pose
            return e

        graph.add(gtsam.CustomFactor(gtsam.noiseModel.Diagonal.Sigmas(self.initial_pose_sigmas), [self.X(0)], error))
        values.insert(self.X(0), gtsam.Pose2(*mean))
        return graph, values

    def add(self, record: Record, pose_at: Callable[[int], object]):
        """(graph, values): the factors ``record`` adds and the guesses of the variables it brings."""
        graph, values = self.gtsam.NonlinearFactorGraph(), self.gtsam.Values()
        if isinstance(record, Measurement):
            self._sightings(record, pose_at, graph, values)
        else:
            self._motion(record, pose_at(self.X(self.k)), graph, values)
        return graph, values

    def _motion(self, record: Record, pose, graph, values) -> None:
        gtsam, k = self.gtsam, self.k
        if isinstance(record, Control):
            d, alpha = record.d, record.alpha

            def error(factor, v, H):
                keys = factor.keys()
                e, H_pose, H_moved = control_error(pose_vector(v.atPose2(keys[0])), pose_vector(v.atPose2(keys[1])), d, alpha)
                if H is not None:
                    H[0], H[1] = H_pose, H_moved
                return e

            graph.add(gtsam.CustomFactor(gtsam.noiseModel.Gaussian.Covariance(self.R), [self.X(k), self.X(k + 1)], error))
            guess = gtsam.Pose2(*motion(pose_vector(pose), d, alpha))
        else:
            delta = gtsam.Pose2(*record.delta)
            graph.add(gtsam.BetweenFactorPose2(self.X(k), self.X(k + 1), delta, gtsam.noiseModel.Gaussian.Covariance(np.array(record.cov))))
            guess = pose.compose(delta)
        values.insert(self.X(k + 1), guess)
        self.k = k + 1

    def _sightings(self, record: Measurement, pose_at, graph, values) -> None:
        model, k = self.measurement, self.k
        for j, z, Q in zip(record.landmark_ids, record.z, self.measurement.noise(record)):
            noise = self.gtsam.noiseModel.Gaussian.Covariance(np.array(Q))
            z = np.asarray(z, dtype=np.float64)
            if j in self.placed:
                graph.add(self._sighting(self.X(k), self.L(j), z, noise))
            elif isinstance(model, Invertible):
                values.insert(self.L(j), model.initialise(pose_vector(pose_at(self.X(k))), z)[0])
                graph.add(self._sighting(self.X(k), self.L(j), z, noise))
                self.placed.add(j)
            else:
                self.waiting.setdefault(j, []).append((k, z, noise))
                self._start(j, pose_at, graph, values)

    def _start(self, j: int, pose_at, graph, values) -> None:
        """Landmark j's variable and its factors so far, once the model's ``guess`` finds it."""
        seen = self.waiting[j]
        model: Guessing = self.measurement
        if len(seen) < model.min_observations:
            return
        poses = np.array([pose_vector(pose_at(self.X(k))) for k, _, _ in seen])
        if (guess := model.guess(poses, np.array([z for _, z, _ in seen]))) is None:
            return
        values.insert(self.L(j), np.asarray(guess, dtype=np.float64))
        for k, z, noise in self.waiting.pop(j):
            graph.add(self._sighting(self.X(k), self.L(j), z, noise))
        self.placed.add(j)


def _sighting_factor(gtsam, unstable, model) -> Callable[[int, int, Vector, object], object]:
    """The factor of one sighting z of landmark key L from pose key X, for ``model``'s components."""
    factors = {
        ("bearing", "range"): lambda X, L, z, noise: gtsam.BearingRangeFactor2D(X, L, gtsam.Rot2(z[0]), z[1], noise),
        ("bearing",): lambda X, L, z, noise: gtsam.BearingFactor2D(X, L, gtsam.Rot2(z[0]), noise),
        ("range",): lambda X, L, z, noise: gtsam.RangeFactor2D(X, L, z[0], noise),
        ("x", "y"): lambda X, L, z, noise: unstable.DeltaFactor(X, L, z, noise),  # a robot-frame point
    }
    components = tuple(name for name, _ in model.components)
    if components not in factors:
        raise SlamvizError(f"the batch solution has no factor for a sensor of {', '.join(components)}")
    return factors[components]


def world_covariance(pose: Pose, tangent: Matrix) -> Matrix:
    """A pose's covariance in the world frame from gtsam's, in its tangent (``prior_error``'s v):
    J C J^T with J = blockdiag(Rot(theta), 1)."""
    J = rotation(pose[2])
    return J @ tangent @ J.T


def pose_vector(pose) -> Vector:
    """(x, y, theta) of a ``gtsam.Pose2``."""
    return np.array([pose.x(), pose.y(), pose.theta()])
