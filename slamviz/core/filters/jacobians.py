"""Where the filter evaluates its Jacobians (ALGORITHMS.md "Consistent EKF-SLAM").

The plain EKF linearises every motion and measurement at the latest estimate. Different Jacobians
of the same state then use different points, and the linearised system appears to observe the
global heading: P shrinks along a direction no measurement informs. The other choices keep the
true system's three unobservable directions (global x, y and heading),

    N(p, l_1, ..., l_k) = [[I_2, J p], [0, 1], [I_2, J l_1], ..., [I_2, J l_k]],  J = [[0, -1], [1, 0]]

(columns: translate the world in x, in y, turn it about the origin), out of the observability
matrix [H_0; H_1 Phi_0; H_2 Phi_1 Phi_0; ...]:

- ``first-estimate`` (Huang, Mourikis and Roumeliotis 2008): every Jacobian of a state at its first
  estimate. Motion Phi = [[I_2, J (p_{k+1|k} - p_{k|k-1})], [0, 1]]; measurement H at the pose's
  p_{k|k-1} and each landmark's position when it was placed.
- ``observability-constrained`` (Huang et al. 2010): Phi as above; H at the latest estimate, then
  its nearest matrix (Frobenius norm) with H N = 0, N at the first estimates:
  H* = H - H N (N^T N)^-1 N^T over the pose and the landmark's columns.
- ``ideal``: every Jacobian at the true state (data with a true trajectory: simulated, Plaza),
  seen from the filter's initial pose: the truth moved rigidly so that its first pose lands on
  the filter's initial estimate. A start drawn from the prior puts the filter's whole world off the truth's by a
  global turn and shift that no measurement reveals (the unobservable directions); Jacobians at
  the unmoved truth would be off by that turn. This is the ceiling of any choice.

A landmark placed mid-run enters with L_p, its position's Jacobian with respect to the pose; the
consistent choices write it [I_2, J (l - p)] at their own pose point (the prediction, or the
truth), so that L_p carries the pose's rows of N into the landmark's: N's [I_2, J l]. Taken at
the corrected pose instead, every landmark placed after the first line would break the rank.

Only the Jacobians move: z_hat and the innovation stay at the latest estimate. Phi's form holds for
every motion model in ``core.models`` (each moves the robot in its own frame, so its G is
[[I_2, J (p' - p)], [0, 1]]); tests check that, and that each model's H is zero along N.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol

import numpy as np

from slamviz.core.errors import SlamvizError
from slamviz.core.filters.linearisation import Linearisation
from slamviz.core.models import MeasurementModel
from slamviz.core.numerics import Matrix, Pose
from slamviz.core.records import Dataset, Measurement
from slamviz.core.steps import Placement

#: The choices, the plain EKF's first.
JACOBIANS = ("current", "first-estimate", "observability-constrained", "ideal")


def placed_from(pose: Pose, points: Matrix) -> Matrix:
    """[I_2, J (l - p)] for points l (m, 2) held rigidly by ``pose`` p: (m, 2, 3), their positions'
    Jacobian with respect to the pose (a planar placement's L_p, module docstring); at p = 0 they
    are the points' rows of N."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    L = np.zeros((len(points), 2, 3))
    L[:, 0, 0] = L[:, 1, 1] = 1.0
    L[:, 0, 2], L[:, 1, 2] = -(points[:, 1] - pose[1]), points[:, 0] - pose[0]
    return L


def translation_column(before: Pose, after: Pose) -> Matrix:
    """Phi = [[1, 0, -(y' - y)], [0, 1, x' - x], [0, 0, 1]]: a planar move's Jacobian written with
    the positions of both its ends (ALGORITHMS.md, FEJ-EKF's motion Jacobian): the moved position's
    ``placed_from`` the pose before, and the heading carried over."""
    return np.vstack([placed_from(before, np.asarray(after)[:2])[0], [0.0, 0.0, 1.0]])


def _with_L_pose(placements: tuple[Placement, ...], L: Matrix) -> tuple[Placement, ...]:
    return tuple(dataclasses.replace(p, L_pose=L_i) for p, L_i in zip(placements, L))


def unobservable_basis(pose: Pose, landmarks: Matrix) -> Matrix:
    """N restricted to the pose and landmarks (m, 2): (m, 5, 3), one [[I_2, J p], [0, 1], [I_2, J l]]
    per landmark (module docstring): the pose's rows a move from the origin to p, the landmark's
    ``placed_from`` the origin."""
    origin = np.zeros(3)
    pose_rows = np.broadcast_to(translation_column(origin, pose), (len(landmarks), 3, 3))
    return np.concatenate([pose_rows, placed_from(origin, landmarks)], axis=1)


def constrained(H: Matrix, N: Matrix) -> Matrix:
    """H* = H - H N (N^T N)^-1 N^T: the nearest H (Frobenius norm) with H* N = 0, stacks (m, d, 5)
    and (m, 5, 3) (Huang et al. 2010, OC-EKF)."""
    Nt = np.swapaxes(N, 1, 2)
    return H - (H @ N) @ np.linalg.solve(Nt @ N, Nt)


class Jacobians(Protocol):
    """The engine's linearisation points: told of every move, placement and removal, asked for the
    motion Jacobian Phi and each correction's H."""

    name: str

    def motion(self, G: Matrix, before: Pose, after: Pose) -> Matrix:
        """Phi for the move from ``before`` to ``after`` (estimates), G the model's at ``before``."""
        ...

    def measurement(self, lin: Linearisation, model: MeasurementModel) -> Linearisation:
        """``lin`` (H at the latest estimate) with the H this choice uses."""
        ...

    def placing(self, placements: tuple[Placement, ...]) -> tuple[Placement, ...]:
        """The placements about to enter the state, their L_p at this choice's point (module
        docstring); their means are the landmarks' first estimates."""
        ...

    def forgot(self, ids: tuple[int, ...] | list[int]) -> None:
        """Landmarks ``ids`` left the state."""
        ...

    def describe(self, landmark: int) -> str:
        """Where the H of the latest correction of ``landmark`` was evaluated, in words ("" for
        the plain EKF, whose H is docs/model.md's)."""
        ...


class Current:
    """The plain EKF: every Jacobian at the latest estimate (docs/model.md)."""

    name = "current"

    def motion(self, G: Matrix, before: Pose, after: Pose) -> Matrix:
        return G

    def measurement(self, lin: Linearisation, model: MeasurementModel) -> Linearisation:
        return lin

    def placing(self, placements: tuple[Placement, ...]) -> tuple[Placement, ...]:
        return placements

    def forgot(self, ids: tuple[int, ...] | list[int]) -> None:
        pass

    def describe(self, landmark: int) -> str:
        return ""


class FirstEstimates:
    """FEJ-EKF (module docstring): the pose's first estimate p_{k|k-1} (the prediction, or the
    initial pose before any move) and each landmark's placement."""

    name = "first-estimate"

    def __init__(self, initial_pose: Pose) -> None:
        self.pose = np.array(initial_pose, dtype=np.float64)
        self.landmarks: dict[int, np.ndarray] = {}

    def motion(self, G: Matrix, before: Pose, after: Pose) -> Matrix:
        Phi = translation_column(self.pose, after)
        self.pose = np.array(after, dtype=np.float64)
        return Phi

    def first(self, ids: tuple[int, ...]) -> Matrix:
        """The landmarks' first estimates, (m, 2)."""
        return np.array([self.landmarks[j] for j in ids]).reshape(-1, 2)

    def measurement(self, lin: Linearisation, model: MeasurementModel) -> Linearisation:
        _, H_pose, H_landmark = model.predict(self.pose.copy(), self.first(lin.ids))
        return dataclasses.replace(lin, H_pose=H_pose, H_landmark=H_landmark)

    def placing(self, placements: tuple[Placement, ...]) -> tuple[Placement, ...]:
        for p in placements:
            self.landmarks[p.landmark] = np.array(p.mean, dtype=np.float64)
        return _with_L_pose(placements, placed_from(self.pose, self.first(tuple(p.landmark for p in placements))))

    def forgot(self, ids: tuple[int, ...] | list[int]) -> None:
        for j in ids:
            self.landmarks.pop(j, None)

    def describe(self, landmark: int) -> str:
        if landmark not in self.landmarks:  # forgotten right after its correction
            return f"H at the first estimates (L{landmark}'s left the state with it)"
        return f"H at the first estimates: {_points(self.pose, landmark, self.landmarks[landmark], 'placed')}"


class ObservabilityConstrained(FirstEstimates):
    """OC-EKF (module docstring): FEJ's Phi; H at the latest estimate, projected onto H N = 0 with
    N at the first estimates."""

    name = "observability-constrained"

    def measurement(self, lin: Linearisation, model: MeasurementModel) -> Linearisation:
        H = np.concatenate([lin.H_pose, lin.H_landmark], axis=-1)  # (m, d, 5)
        H = constrained(H, unobservable_basis(self.pose, self.first(lin.ids)))
        return dataclasses.replace(lin, H_pose=H[..., :3], H_landmark=H[..., 3:])

    def describe(self, landmark: int) -> str:
        where = (f" ({_points(self.pose, landmark, self.landmarks[landmark], 'placed')})" if landmark in self.landmarks
                 else f" (L{landmark}'s left the state with it)")
        return "H at the latest estimate, projected to see no shift or turn of the whole world at the first estimates" + where


class AtTruth:
    """The ideal EKF (module docstring): Phi between the true poses before and after each move, H
    at the true pose and landmarks. ``poses`` (controls + 1, 3): the true pose after each move."""

    name = "ideal"

    def __init__(self, poses: Matrix, landmarks: dict[int, np.ndarray]) -> None:
        self.poses, self.landmarks, self.moves = poses, landmarks, 0

    def motion(self, G: Matrix, before: Pose, after: Pose) -> Matrix:
        Phi = translation_column(self.poses[self.moves], self.poses[self.moves + 1])
        self.moves += 1
        return Phi

    def measurement(self, lin: Linearisation, model: MeasurementModel) -> Linearisation:
        true_landmarks = np.array([self.landmarks[j] for j in lin.ids]).reshape(-1, 2)
        _, H_pose, H_landmark = model.predict(self.poses[self.moves].copy(), true_landmarks)
        return dataclasses.replace(lin, H_pose=H_pose, H_landmark=H_landmark)

    def placing(self, placements: tuple[Placement, ...]) -> tuple[Placement, ...]:
        true = np.array([self.landmarks[p.landmark] for p in placements]).reshape(-1, 2)
        return _with_L_pose(placements, placed_from(self.poses[self.moves], true))

    def forgot(self, ids: tuple[int, ...] | list[int]) -> None:
        pass

    def describe(self, landmark: int) -> str:
        pose = self.poses[self.moves]
        return f"H at the true state, seen from the filter's start: {_points(pose, landmark, self.landmarks[landmark], 'true')}"


def _points(pose: Pose, landmark: int, position: Matrix, how: str) -> str:
    """"the pose as predicted (x, y, theta) and L3 as placed (x, y)", in metres and degrees."""
    said = "true pose" if how == "true" else "pose as predicted"
    return (
        f"the {said} ({pose[0]:.2f}, {pose[1]:.2f}, {np.degrees(pose[2]):.1f} deg) and L{landmark} "
        f"{'at its true position' if how == 'true' else 'as placed'} ({position[0]:.2f}, {position[1]:.2f})"
    )


def jacobians_for(choice: str, initial_pose: Pose, dataset: Dataset | None = None) -> Jacobians:
    """The linearisation points ``choice`` names (a ``JACOBIANS`` entry); ``ideal`` reads the
    true poses and landmarks of ``dataset``."""
    if choice == "current":
        return Current()
    if choice == "first-estimate":
        return FirstEstimates(initial_pose)
    if choice == "observability-constrained":
        return ObservabilityConstrained(initial_pose)
    if choice == "ideal":
        return AtTruth(*_true_states(dataset, initial_pose))
    raise SlamvizError(f"unknown --jacobians {choice!r}; choose from {', '.join(JACOBIANS)}")


def _true_states(dataset: Dataset | None, initial_pose: Pose) -> tuple[Matrix, dict[int, np.ndarray]]:
    """The true pose after each move and the true landmarks, seen from ``initial_pose`` (module
    docstring, ``ideal``)."""
    truth = dataset.truth if dataset is not None else None
    if truth is None or truth.poses is None:
        where = f"{dataset.path}: " if dataset is not None else ""
        raise SlamvizError(
            f"{where}--jacobians ideal evaluates every Jacobian at the true state, and this data has no true "
            "trajectory: use a simulated log (slamviz simulate) or another --jacobians"
        )
    moved = [0] + [i + 1 for i, record in enumerate(dataset.records) if not isinstance(record, Measurement)]
    poses = np.array(truth.poses, dtype=np.float64)[moved]
    start, true_start = np.asarray(initial_pose, dtype=np.float64), poses[0].copy()
    turn = start[2] - true_start[2]
    c, s = np.cos(turn), np.sin(turn)

    def seen(points: Matrix) -> Matrix:  # p' = Rot(turn) (p - true start) + start
        return (points - true_start[:2]) @ np.array([[c, s], [-s, c]]) + start[:2]

    poses[:, :2], poses[:, 2] = seen(poses[:, :2]), poses[:, 2] + turn
    return poses, {j: seen(np.asarray(l, dtype=np.float64)) for j, l in truth.landmarks.items()}
