"""Worlds with full ground truth, simulated with the models of docs/model.md.

The true robot follows the motion model with noise drawn from R (robot frame, rotated into the
world); every measurement is the measurement model of the true state plus noise drawn from Q,
for the landmarks the sensor sees (within ``max_range`` and the field of view). The world comes
from one random stream and the noise from another, so Monte Carlo runs share a world.

Every run is one the formats can carry: a noisy range that is not positive is redrawn (the range
noise conditioned on r > 0) from a third stream, so every other number of the run is the same
draw it would be without; a run whose numbers overflow is refused.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from slamviz.core.models.bearing_only import BEARING_ONLY
from slamviz.core.models.course import COURSE, Sigmas
from slamviz.core.numerics import Matrix, wrap
from slamviz.core.records import Control, Dataset, Measurement, Record, Truth, measurement, read_only
from slamviz.dataset.city import city_world
from slamviz.dataset.course import format_course
from slamviz.dataset.log import BEARING, format_log
from slamviz.dataset.world import World

#: The course's ground-truth landmarks (docs/model.md "Evaluation").
COURSE_LANDMARKS = ((3.0, 6.0), (3.0, 12.0), (7.0, 8.0), (7.0, 14.0), (11.0, 6.0), (11.0, 12.0))
DEFAULT_SEED = 16833
SCENARIOS = ("course", "loop", "random", "grid", "city")
FORMATS = ("course", "log")


def true_measure(pose: np.ndarray, landmark: np.ndarray) -> tuple[float, float]:
    """(wrap(atan2(dy, dx) - theta), sqrt(dx^2 + dy^2)): docs/model.md "Measurement", as ``models.measure``.

    The simulator evaluates the models in scalar libm arithmetic (``math``) rather than numpy's
    vector kernels, which pick other instructions on other CPUs: the files it writes are then the
    same bytes on every machine (the bundled data is checked byte for byte)."""
    dx, dy = float(landmark[0]) - float(pose[0]), float(landmark[1]) - float(pose[1])
    return float(wrap(math.atan2(dy, dx) - float(pose[2]))), math.hypot(dx, dy)


def true_move(pose: np.ndarray, d: float, alpha: float, noise: np.ndarray = np.zeros(3)) -> np.ndarray:
    """The motion of docs/model.md plus robot-frame ``noise`` rotated by Rot(theta), theta before the
    move (the heading left unwrapped); scalar libm arithmetic as in ``true_measure``."""
    x, y, theta = (float(v) for v in pose)
    c, s = math.cos(theta), math.sin(theta)
    nx, ny, ntheta = (float(v) for v in noise)
    return np.array([x + d * c + (c * nx - s * ny), y + d * s + (s * nx + c * ny), theta + alpha + ntheta])


@dataclass(frozen=True)
class Sensor:
    """Which landmarks are seen: true range at most ``max_range``, |true bearing| at most fov/2,
    each detected with probability ``detection``; plus Poisson(``clutter``) false returns per scan,
    uniform over the area the sensor covers (which then needs a finite range)."""

    max_range: float = np.inf
    fov: float = 2 * np.pi  # radians
    detection: float = 1.0
    clutter: float = 0.0
    bearing_only: bool = False  # a camera with no depth: each observation is beta alone

    def __post_init__(self) -> None:
        if not 0 < self.detection <= 1:
            raise ValueError(f"the detection probability must be in (0, 1], not {self.detection:g}")
        if not 0 <= self.clutter < np.inf:
            raise ValueError(f"the clutter rate must be a finite number >= 0, not {self.clutter:g}")
        if self.clutter and not np.isfinite(self.max_range):
            raise ValueError("clutter is drawn within the sensor's range: give --range")
        if self.clutter and self.bearing_only:
            raise ValueError("a bearing-only sensor's returns can't be associated without ids: no clutter with it")

    def clutter_returns(self, rng: np.random.Generator) -> Matrix:
        """False returns (k, 2) as (beta, r): k ~ Poisson(clutter), uniform over the sector of radius
        ``max_range`` and angle ``fov`` (r = R sqrt(u): uniform in area, not in range)."""
        k = rng.poisson(self.clutter)
        beta = rng.uniform(-self.fov / 2, self.fov / 2, k)
        r = self.max_range * np.sqrt(rng.uniform(0.0, 1.0, k))
        return np.stack([beta, r], axis=-1)

    def visible(self, pose: np.ndarray, landmarks: Matrix) -> np.ndarray:
        """Which ``landmarks`` are seen from ``pose`` (none at the sensor itself: no bearing there).
        Only those in the square of the range round the robot are measured (scalar libm, as
        ``true_measure``), so a big world costs a vector comparison per landmark."""
        seen = np.zeros(len(landmarks), dtype=bool)
        near = np.arange(len(landmarks))
        if np.isfinite(self.max_range) and len(landmarks):
            near = np.flatnonzero((np.abs(landmarks - np.asarray(pose[:2], dtype=np.float64)) <= self.max_range).all(axis=1))
        z = np.array([true_measure(pose, landmarks[j]) for j in near]).reshape(-1, 2)
        seen[near] = (z[:, 1] > 0) & (z[:, 1] <= self.max_range) & (np.abs(z[:, 0]) <= self.fov / 2)
        return seen


@dataclass(frozen=True, eq=False)
class Simulation:
    """A simulated run: the records a filter sees and the truth behind them."""

    first: Measurement
    records: tuple[Record, ...]
    truth: Truth
    model: str = COURSE.name

    def dataset(self, name: str = "simulated") -> Dataset:
        """The run as a parsed slamviz log would give it."""
        return Dataset(name, "log", len(self.truth.landmarks), self.first, self.records, self.truth, model=self.model)


def course_world(steps: int | None = None) -> World:
    """The course: its 6 landmarks; 3 m straight four times, then 1 m and a 60 degree left turn,
    five times round, then four more straight legs (29 controls, as in the course file);
    ``steps`` repeats or cuts that pattern."""
    cycle = [(3.0, 0.0)] * 4 + [(1.0, np.pi / 3)]
    n = 29 if steps is None else steps
    return World(np.array(COURSE_LANDMARKS), tuple(cycle[i % len(cycle)] for i in range(n)))


def loop_world(landmarks: int, steps: int, rng: np.random.Generator, radius: float = 10.0, per_lap: int = 36) -> World:
    """A circle of ``radius`` driven in ``steps`` equal controls, ``per_lap`` to a lap (36: 1.7 m
    legs, 10 degree turns), lap after lap when ``steps`` asks for more (the long runs where the
    plain EKF's inconsistency builds up); landmarks scattered in a ring around it (inside and
    outside, within 40% of the radius)."""
    angle = rng.uniform(0, 2 * np.pi, landmarks)
    ring = radius * (1 + rng.uniform(-0.4, 0.4, landmarks))
    centre = np.array([0.0, radius])  # the robot starts at the origin heading along +x
    points = centre + ring[:, None] * np.array([(math.sin(a), -math.cos(a)) for a in angle]).reshape(-1, 2)
    step = 2 * np.pi / per_lap
    chord = 2 * radius * math.sin(step / 2)
    return World(points, ((chord, step),) * steps)


def random_world(landmarks: int, steps: int, rng: np.random.Generator, size: float = 30.0) -> World:
    """Landmarks uniform in a ``size`` x ``size`` box around the start, and a wandering path of
    2 m legs that turns back toward the centre when it nears the edge."""
    points = rng.uniform(-size / 2, size / 2, (landmarks, 2))
    return World(points, wander(steps, rng, size))


def grid_world(landmarks: int, steps: int, rng: np.random.Generator, spacing: float = 2.5) -> World:
    """Landmarks on a square grid of pitch ``spacing`` round the start, each moved by up to a tenth
    of the pitch (so neighbours are 0.8 to 1.2 pitches apart, 2 to 3 m by default: never on top of
    each other, what a data association can resolve), and the wandering path of ``random_world``
    inside it."""
    side = math.ceil(math.sqrt(landmarks))
    cells = (np.arange(side) - (side - 1) / 2) * spacing
    grid = np.stack(np.meshgrid(cells, cells), axis=-1).reshape(-1, 2)[:landmarks]
    points = grid + rng.uniform(-0.1 * spacing, 0.1 * spacing, grid.shape)
    return World(points, wander(steps, rng, side * spacing))


def wander(steps: int, rng: np.random.Generator, size: float) -> tuple[tuple[float, float], ...]:
    """2 m legs with N(0, 0.3 rad) turns, turning back toward the centre of a ``size`` box when the
    point 6 m ahead would leave its inner 80%."""
    controls, pose = [], np.zeros(3)
    for _ in range(steps):
        d = 2.0
        alpha = rng.normal(0.0, 0.3)
        ahead = true_move(pose, 3 * d, 0.0)[:2]
        if np.abs(ahead).max() > 0.4 * size:
            home = math.atan2(-pose[1], -pose[0])
            alpha = float(np.clip(wrap(home - pose[2]), -0.6, 0.6))
        controls.append((d, float(alpha)))
        pose = true_move(pose, d, alpha)
    return tuple(controls)


def make_world(
    scenario: str, landmarks: int | None, steps: int | None, rng: np.random.Generator, step_length: float = 2.0,
    measure_every: int = 1,
) -> World:
    """The world of ``scenario``; ``landmarks`` and ``steps`` default per scenario (``step_length``
    and ``measure_every``: the city's)."""
    if scenario == "course":
        if landmarks not in (None, 6):
            raise ValueError("the course scenario has its 6 landmarks")
        return course_world(steps)
    if scenario == "loop":
        return loop_world(20 if landmarks is None else landmarks, 36 if steps is None else steps, rng)
    if scenario == "random":
        return random_world(30 if landmarks is None else landmarks, 60 if steps is None else steps, rng)
    if scenario == "grid":
        return grid_world(200 if landmarks is None else landmarks, 500 if steps is None else steps, rng)
    if scenario == "city":
        landmarks, steps = 2000 if landmarks is None else landmarks, 2000 if steps is None else steps
        return city_world(landmarks, steps, rng, step_length=step_length, measure_every=measure_every)
    raise ValueError(f"unknown scenario {scenario!r}; choose from {SCENARIOS}")


def simulate(
    world: World,
    sigmas: Sigmas,
    rng: np.random.Generator,
    sensor: Sensor = Sensor(),
    start: np.ndarray | tuple[float, float, float] = (0.0, 0.0, 0.0),
    redraw: np.random.Generator | None = None,
    hide_ids: bool = False,
    scene: np.random.Generator | None = None,
) -> Simulation:
    """Drive ``world``'s controls from ``start`` with motion noise and observe what ``sensor`` sees;
    ranges that come out not positive are redrawn from ``redraw`` (default: ``rng`` itself).
    Missed detections, clutter and the order of a scan's returns are drawn from ``scene`` (default
    ``rng``). With ``hide_ids`` every measurement is a scan: its returns (clutter among them) in
    random order, their true landmarks kept as the scan's ``sources``.
    A ValueError if the run's numbers overflow."""
    landmarks = world.landmarks
    sensor_sigma = np.array([sigmas.sigma_beta, sigmas.sigma_r])
    motion_sigma = np.array([sigmas.sigma_x, sigmas.sigma_y, sigmas.sigma_alpha])
    line = 1

    if sensor.clutter and not hide_ids:
        raise ValueError("clutter returns have no landmark id: hide the ids (--hide-ids) to simulate them")
    if sensor.bearing_only and hide_ids:
        raise ValueError("a bearing-only sensor's returns can't be associated without ids: keep the ids")
    scene = scene or rng

    def observe(pose: np.ndarray) -> Measurement:
        ids = np.flatnonzero(sensor.visible(pose, landmarks))
        if sensor.detection < 1:
            ids = ids[scene.uniform(size=len(ids)) < sensor.detection]
        true_z = np.array([true_measure(pose, landmarks[j]) for j in ids]).reshape(-1, 2)
        z = true_z + rng.normal(size=true_z.shape) * sensor_sigma
        z[:, 0] = wrap(z[:, 0])
        z[:, 1] = redraw_nonpositive(true_z[:, 1], z[:, 1], sigmas.sigma_r, redraw or rng)
        if sensor.bearing_only:  # the same draws, the range dropped
            return Measurement(tuple(int(j) for j in ids), read_only(z[:, :1].copy()), line)
        if not hide_ids:
            return measurement(tuple(int(j) for j in ids), z, line)
        returns = np.concatenate([z, sensor.clutter_returns(scene)])
        sources = [int(j) for j in ids] + [None] * (len(returns) - len(ids))
        order = scene.permutation(len(returns))
        return measurement(None, returns[order], line, tuple(sources[i] for i in order))

    pose = np.array(start, dtype=np.float64)
    poses = [pose]
    with np.errstate(all="ignore"):  # an overflow is refused below, once
        first = observe(pose)
        records: list[Record] = []
        for step, command in enumerate(world.commands(), start=1):
            d, alpha = command(pose)
            line += 1
            records.append(Control(d, alpha, line))
            pose = true_move(pose, d, alpha, rng.normal(size=3) * motion_sigma)
            pose[2] = wrap(pose[2])
            poses.append(pose)
            if step % world.measure_every == 0:
                line += 1
                records.append(observe(pose))
                poses.append(pose)
    measured = [r.z for r in (first, *records) if isinstance(r, Measurement)]
    if not (np.isfinite(poses).all() and all(np.isfinite(z).all() for z in measured)):
        raise ValueError("the simulated run overflows double precision; choose smaller --sim-sigma-* values")
    truth = Truth(
        {j: read_only(landmarks[j].copy()) for j in range(len(landmarks))},
        read_only(np.array(poses)),
    )
    return Simulation(first, tuple(records), truth, BEARING_ONLY.name if sensor.bearing_only else COURSE.name)


def redraw_nonpositive(true_r: np.ndarray, noisy: np.ndarray, sigma: float, redraw: np.random.Generator) -> np.ndarray:
    """``noisy`` = ``true_r`` + sigma n with each range that is not > 0 redrawn from ``redraw``
    until it is: r ~ N(true_r, sigma^2) conditioned on r > 0 (each draw succeeds with probability
    at least 1/2, as true_r > 0)."""
    r = noisy.copy()
    for i in np.flatnonzero(~(r > 0) & np.isfinite(r)):
        while not r[i] > 0:
            r[i] = true_r[i] + sigma * redraw.normal()
    return r


def redraw_rng(seed: int, run: int = 0) -> np.random.Generator:
    """The stream that redraws the ranges that come out not positive: a third one, so the noise
    stream's draws stay where they are."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2, run)))


def scene_rng(seed: int, run: int = 0) -> np.random.Generator:
    """The stream of missed detections, clutter and return order: a fourth one, so that a run
    without them draws what it always drew."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(3, run)))


def rngs(seed: int, run: int = 0) -> tuple[np.random.Generator, np.random.Generator]:
    """(world, noise) random streams: the world depends on ``seed`` only, the noise on the run too."""
    world = np.random.SeedSequence(seed, spawn_key=(0,))
    noise = np.random.SeedSequence(seed, spawn_key=(1, run))
    return np.random.default_rng(world), np.random.default_rng(noise)


@dataclass(frozen=True)
class Scenario:
    """Everything that defines a simulated run except the noise draw: the world, the sensor, the
    injected noise, and the true start: exactly at 0, or drawn from N(0, diag(start_sigmas)^2)."""

    name: str = "course"
    landmarks: int | None = None
    steps: int | None = None
    sensor: Sensor = Sensor()
    sigmas: Sigmas = Sigmas()
    seed: int = DEFAULT_SEED
    start_sigmas: tuple[float, float, float] | None = None
    hide_ids: bool = False
    step_length: float = 2.0  # the city's metres per control
    measure_every: int = 1  # the city's controls per measurement

    def run(self, run: int = 0) -> Simulation:
        """Run number ``run``: the same world for every run, fresh noise for each."""
        world_rng, noise_rng = rngs(self.seed, run)
        world = make_world(self.name, self.landmarks, self.steps, world_rng, self.step_length, self.measure_every)
        start = np.zeros(3)
        if self.start_sigmas is not None:
            start = noise_rng.normal(size=3) * np.array(self.start_sigmas)
        return simulate(
            world, self.sigmas, noise_rng, self.sensor, start, redraw_rng(self.seed, run), self.hide_ids,
            scene_rng(self.seed, run),
        )

    def settings(self) -> dict[str, str]:
        """The settings a log file records."""
        out = {"scenario": self.name, "seed": str(self.seed)}
        out |= {"landmarks": str(self.landmarks)} if self.landmarks is not None else {}
        out |= {"steps": str(self.steps)} if self.steps is not None else {}
        out |= {"range": repr(self.sensor.max_range), "fov_deg": f"{np.degrees(self.sensor.fov):.12g}"}
        out |= {"start_sigmas": "none" if self.start_sigmas is None else " ".join(map(repr, self.start_sigmas))}
        out |= {f"sim_{name}": repr(value) for name, value in self.sigmas.as_dict().items()}
        out |= {"detection_prob": repr(self.sensor.detection)} if self.sensor.detection < 1 else {}
        out |= {"clutter": repr(self.sensor.clutter)} if self.sensor.clutter else {}
        out |= {"hide_ids": "yes"} if self.hide_ids else {}
        out |= {"sensor": BEARING} if self.sensor.bearing_only else {}
        out |= {"step_length": repr(self.step_length), "measure_every": str(self.measure_every)} if self.name == "city" else {}
        return out


def simulation_text(sim: Simulation, scenario: Scenario, format: str | None = None) -> str:
    """The run as a file of ``format``: the course format (a ValueError naming what that format
    cannot say, e.g. the first update that misses a landmark) or the slamviz log with the settings;
    None: the course format when the run fits it, else the log."""
    misfit = course_misfit(sim, scenario)
    if format is None:
        format = "log" if misfit else "course"
    if format == "log":
        return format_log(sim.first, sim.records, sim.truth, scenario.settings())
    if misfit:
        raise ValueError(misfit)
    return format_course(sim.first, sim.records)


def course_misfit(sim: Simulation, scenario: Scenario) -> str | None:
    """Why the course format cannot hold the run (it gives every landmark at every update in a
    fixed order), or None when it can."""
    every = tuple(range(len(sim.truth.landmarks)))
    if scenario.sensor.bearing_only:
        return "the course format holds ranges and bearings; a bearing-only run needs --format log"
    if scenario.hide_ids:
        return "the course format gives every landmark in a fixed order; hidden ids need --format log"
    if len(every) < 2:
        return (
            "the course format needs at least 2 landmarks (with one, a 2-number line could be a control "
            "or a measurement); use --format log"
        )
    for step, record in enumerate((sim.first, *sim.records)):
        ids = getattr(record, "landmark_ids", every)
        if ids != every:
            missing = sorted(set(every) - set(ids))
            return (
                f"the course format needs every landmark measured at every update, but "
                f"landmark {missing[0]} is not seen at step {step} (range {scenario.sensor.max_range:g} m, "
                f"field of view {np.degrees(scenario.sensor.fov):g} degrees); use --format log"
            )
    return None
