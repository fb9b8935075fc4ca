"""A filter that decides its own data association: nearest neighbour or JCBB in front of the EKF.

Each scan is associated against the state before it (``core.association``): the returns paired with
a landmark correct it, the returns far from every landmark start new ones, the rest are discarded.
The engine then takes the scan relabelled with the chosen ids, in its own update mode (JCBB's
pairing in one stacked correction with ``--update batch``). Landmark ids are the filter's own,
0, 1, 2 ... in the order they were started; ``origins`` says which true landmark each was
started from, when the data says it, so that a map can be scored against the truth (a landmark
started from a clutter return stands for the first true landmark a return of which it is paired
with: that pairing is counted wrong, the later ones against the landmark it has become).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from slamviz.core.association.config import AssociationConfig
from slamviz.core.association.decisions import Association, Return, Tally, judge
from slamviz.core.association.gating import Prediction, chi2_gate, distances, predict_all, within_reach
from slamviz.core.association.jcbb import Search, jcbb
from slamviz.core.association.nn import UNPAIRED, nearest_neighbour
from slamviz.core.filters.layer import Layer
from slamviz.core.filters.protocol import Correction, Filter
from slamviz.core.numerics import Matrix
from slamviz.core.records import Measurement, read_only
from slamviz.core.steps import InitStep, StateSnapshot, UpdateStep

CANDIDATES_SHOWN = 3  # the nearest landmarks a return's decision lists


class Associating(Layer):
    """``engine`` with ``association``'s method ("nn" or "jcbb") choosing each return's landmark.
    It follows the ``Filter`` protocol; its state views are the engine's."""

    def __init__(self, engine: Filter, association: AssociationConfig) -> None:
        super().__init__(engine)
        self.association = association
        self.threshold = chi2_gate(association.gate, 2)
        self.new_threshold = chi2_gate(association.new_landmark_gate, 2)
        self.origins: dict[int, int | None] = {}  # landmark id -> the label of the return that started it
        self.tentative: dict[int, int] = {}  # landmark id -> scans that paired it since it was started
        self.tally = Tally()
        self._next_id = 0

    def __repr__(self) -> str:
        return f"Associating({self.engine!r}, tentative={len(self.tentative)})"

    def snapshot(self) -> StateSnapshot:
        return dataclasses.replace(self.engine.snapshot(), origins=dict(self.origins))

    def forget(self, landmarks: tuple[int, ...] | list[int]) -> None:
        """The engine forgets them; so do the origins and the tentative list."""
        self.engine.forget(landmarks)
        for j in landmarks:
            self.origins.pop(j, None)
            self.tentative.pop(j, None)

    @property
    def confirmed(self) -> int:
        """Landmarks in the map that are not tentative."""
        return len(self.landmark_ids) - len(self.tentative)

    # -- the three operations ----------------------------------------------------------
    def initialise(self, measurement: Measurement) -> InitStep:
        """Every return of the first scan starts a landmark (there is nothing to pair it with)."""
        scan = _Scan(self, measurement)
        scan.settle_unpaired()
        step = self.engine.initialise(scan.relabelled(scan.started))
        return dataclasses.replace(step, association=self._settle(scan.association()))

    def update(self, measurement: Measurement, on_correction: Correction | None = None) -> UpdateStep:
        """Associate the scan against the predicted state and correct with the pairs; then, if
        returns are left, associate those again against the corrected state, correct with the new
        pairs and start the landmarks (so the returns the prediction was wrong about get a second
        chance, and the pairs kept are not only those that agree with it); drop the tentative
        landmarks not paired. One engine update when the first pass pairs every return it can.

        A return paired with a tentative landmark does not correct the state: the landmark is
        forgotten and started again from that return, so that clutter, which is what tentative
        landmarks guard against, never moves the pose or the map."""
        scan = _Scan(self, measurement)
        first = self._restart_tentative(scan, scan.pair())
        step = self.engine.update(scan.relabelled(first), on_correction) if first else None
        second = self._restart_tentative(scan, scan.pair()) if scan.paired and scan.unpaired else []
        scan.settle_unpaired()
        last = self.engine.update(scan.relabelled(second + scan.started), on_correction)
        if step is not None:
            last = _merged(step, last, scan.relabelled(first + second + scan.started))
        return dataclasses.replace(last, association=self._settle(scan.association()))

    def _restart_tentative(self, scan: _Scan, paired: list[int]) -> list[int]:
        """The returns of ``paired`` that correct the state; those paired with a tentative landmark
        forget it (it is started again from them, with the scan's new landmarks)."""
        again = [i for i in paired if scan.landmark[i] in self.tentative]
        if again:
            self.engine.forget([scan.landmark[i] for i in again])
            scan.started += again
        return [i for i in paired if i not in again]

    def _jcbb(self, D2: Matrix, nu: Matrix, Q: Matrix, prediction: Prediction, ids: list[int]) -> Search:
        """JCBB over the landmarks (``ids``, D2's columns) that are a candidate of some return,
        with their joint H P H^T."""
        columns = np.flatnonzero((D2 < self.threshold).any(axis=0))
        c = len(columns)
        H = np.zeros((2 * c, 3 + 2 * c))
        for k, j in enumerate(columns):
            H[2 * k : 2 * k + 2, :3] = prediction.H_pose[j]
            H[2 * k : 2 * k + 2, 3 + 2 * k : 5 + 2 * k] = prediction.H_landmark[j]
        slots = [self.engine.slot(ids[j]) + a for j in columns for a in (0, 1)]
        P_sub = self.engine.covariance_block(np.array([0, 1, 2, *slots], dtype=int))
        HPH = H @ P_sub @ H.T
        return jcbb(D2, nu, Q, columns, HPH, self.association.gate, self.threshold, self.association.budget)

    def _settle(self, association: Association) -> Association:
        """After the engine's update: record the new landmarks' origins, confirm the tentative
        landmarks paired often enough, drop those not paired (``forget``), count the scan."""
        paired = {r.landmark for r in association.returns if r.decision == "paired"}
        confirmed, dropped = [], []
        for landmark in list(self.tentative):
            if landmark not in paired:
                dropped.append(landmark)
                del self.tentative[landmark], self.origins[landmark]
            else:
                self.tentative[landmark] += 1
                if self.tentative[landmark] >= self.association.confirm:
                    confirmed.append(landmark)
                    del self.tentative[landmark]
        if dropped:
            self.engine.forget(dropped)
        for r in association.returns:
            if r.decision == "new":
                self.origins[r.landmark] = r.source
                if self.association.confirm:
                    self.tentative[r.landmark] = 0
            elif r.decision == "paired" and r.tentative:
                self.origins[r.landmark] = r.source  # started again from this return
            elif r.decision == "paired" and r.landmark in self.origins and self.origins[r.landmark] is None:
                self.origins[r.landmark] = r.source  # started from clutter: it stands for what it was first paired with
        settled = dataclasses.replace(
            association, confirmed=tuple(confirmed), dropped=tuple(dropped), map_landmarks=self.confirmed
        )
        self.tally.add(settled)
        return settled


class _Scan:
    """One scan being associated: the returns still unpaired, each return's decision so far, and
    the distances it was last judged by."""

    def __init__(self, filter: Associating, measurement: Measurement) -> None:
        self.filter = filter
        self.measurement = measurement
        self.z = np.asarray(measurement.z, dtype=np.float64)
        self.Q = np.asarray(filter.models.measurement.noise(measurement), dtype=np.float64)
        m = len(self.z)
        self.unpaired = list(range(m))
        self.landmark: dict[int, int] = {}  # return -> the landmark it was paired with or started
        self.nearest = np.full(m, np.inf)  # each return's smallest D^2 to any landmark, over the passes
        self.candidates: dict[int, tuple[tuple[int, float], ...]] = {}
        self.started: list[int] = []  # returns that start a landmark (new, or a tentative one again)
        self.paired: list[int] = []
        self.joint_d2, self.nodes, self.spent = float("nan"), 0, False
        self.gates: tuple = ((), np.zeros((0, 2)), np.zeros((0, 2, 2)))  # ids, centres, covariances
        self.labels = measurement.landmark_ids if measurement.identified else measurement.sources
        self.mapped = {label for label in filter.origins.values() if label is not None}
        self.origins = dict(filter.origins)  # as they were before the scan, for the verdicts

    def pair(self) -> list[int]:
        """Pair the unpaired returns with the landmarks not yet paired in this scan, against the
        state now (nearest neighbour, or JCBB falling back to it); returns the returns paired."""
        f, rows = self.filter, self.unpaired
        taken = set(self.landmark.values())
        ids = [j for j in f.landmark_ids if j not in taken]
        if not rows or not ids:
            return []
        engine = f.engine
        columns = np.array([engine.slot(j) for j in ids]) // 2 - 1  # state order of the landmarks
        means, blocks = engine.landmark_means()[columns], engine.landmark_covariances()[columns]
        pose_rows = engine.pose_rows()
        cross = pose_rows[:, 3:].reshape(3, -1, 2)[:, columns].reshape(3, -1)
        prediction = predict_all(f.models.measurement, engine.x[:3], means, np.hstack([pose_rows[:, :3], cross]), blocks)
        reach = within_reach(f.models.measurement, self.z[rows], self.Q[rows], prediction, max(f.threshold, f.new_threshold))
        if len(reach) == 0:  # no landmark within any gate of these returns
            return []
        ids, means, prediction = [ids[j] for j in reach], means[reach], prediction.take(reach)
        D2, nu = distances(f.models.measurement, self.z[rows], self.Q[rows], prediction)
        if not self.gates[0]:
            self.gates = gate_regions(D2, prediction, means, self.Q[rows], ids, f.new_threshold)
        pairing = nearest_neighbour(D2, f.threshold)
        if f.association.method == "jcbb":
            search = f._jcbb(D2, nu, self.Q[rows], prediction, ids)
            self.nodes += search.nodes
            self.spent = self.spent or search.budget_spent
            if search.pairing is not None:
                pairing = search.pairing
                if np.isnan(self.joint_d2):
                    self.joint_d2 = search.joint_d2
        paired = []
        for k, i in enumerate(rows):
            # over every pass: a landmark another return took in the first is still near this one
            self.nearest[i] = min(self.nearest[i], D2[k].min(initial=np.inf))
            order = np.argsort(D2[k], kind="stable")[:CANDIDATES_SHOWN]
            found = dict(self.candidates.get(i, ())) | {ids[j]: float(D2[k, j]) for j in order if D2[k, j] <= f.new_threshold}
            self.candidates[i] = tuple(sorted(found.items(), key=lambda item: item[1])[:CANDIDATES_SHOWN])
            if pairing[k] != UNPAIRED:
                self.landmark[i] = ids[pairing[k]]
                paired.append(i)
        self.unpaired = [i for i in rows if i not in self.landmark]
        self.paired += paired
        return paired

    def settle_unpaired(self) -> None:
        """Each return left unpaired starts a landmark if it is beyond the new-landmark gate of
        every landmark; the others are discarded."""
        f = self.filter
        for i in self.unpaired:
            if self.nearest[i] > f.new_threshold:
                self.landmark[i] = f._next_id
                f._next_id += 1
                self.started.append(i)
        self.unpaired = [i for i in self.unpaired if i not in self.landmark]

    def relabelled(self, rows: list[int]) -> Measurement:
        """The scan's returns ``rows`` (in scan order), each with the id chosen for it."""
        rows = sorted(rows)
        cov = self.measurement.cov
        return dataclasses.replace(
            self.measurement, landmark_ids=tuple(self.landmark[i] for i in rows),
            z=read_only(self.z[rows]), cov=None if cov is None else read_only(np.asarray(cov)[rows]), sources=None,
        )

    def association(self) -> Association:
        """What was decided, each return scored against its label when the labels are known."""
        f, paired = self.filter, set(self.paired)
        returns = []
        for i in range(len(self.z)):
            landmark = self.landmark.get(i)
            decision = "discarded" if landmark is None else "paired" if i in paired else "new"
            source = None if self.labels is None else self.labels[i]
            verdict = None
            if self.labels is not None:
                verdict = judge(decision, self.origins.get(landmark), source, self.mapped)
            tentative = decision == "paired" and landmark in f.tentative
            returns.append(Return(i, decision, landmark, self.candidates.get(i, ()), source, verdict, tentative))
        a = f.association
        return Association(
            a.method, tuple(returns), a.gate, a.new_landmark_gate, f.threshold, f.new_threshold, self.joint_d2,
            self.nodes, self.spent, labelled=self.labels is not None, gate_ids=self.gates[0],
            gate_centres=self.gates[1], gate_covariances=self.gates[2], scan=self.measurement,
        )


def gate_regions(D2: Matrix, prediction: Prediction, means: Matrix, Q: Matrix, ids: list[int], within: float) -> tuple:
    """(ids, centres, G) of the landmarks some return is within ``within`` of: G_j = H_l^-1 C_j H_l^-T,
    C_j = H_j P H_j^T + mean Q (``Association``'s gate regions)."""
    near = np.flatnonzero((D2 <= within).any(axis=0))
    C = prediction.HPH[near] + Q.mean(axis=0)
    H_inv = np.linalg.inv(prediction.H_landmark[near])
    G = H_inv @ C @ np.swapaxes(H_inv, 1, 2)
    return tuple(ids[j] for j in near), means[near], 0.5 * (G + np.swapaxes(G, 1, 2))


def _merged(first: UpdateStep, second: UpdateStep, record: Measurement) -> UpdateStep:
    """Two engine updates of one scan as one step: from the first's prior to the second's posterior."""
    return UpdateStep(
        record, first.prior, second.posterior, first.innovations + second.innovations,
        first.nis + second.nis, first.dof + second.dof, second.placements,
    )
