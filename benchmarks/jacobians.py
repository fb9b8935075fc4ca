"""Where the Jacobians are evaluated: the plain EKF beside FEJ, OC and the ideal EKF (ALGORITHMS.md
"Consistent EKF-SLAM"), on the same Monte Carlo draws.

Worlds (``slamviz consistency``'s, the simulator's noise the filter's, the true start drawn from the
filter's prior, exact initial cross-covariances):
  course   the course's 6 landmarks and 29 controls, the course's noise and heading prior 0.1 rad,
           sequential updates (the course run)
  loop     20 landmarks round a 10 m circle, 2000 steps (55 laps of 36): with the course's noise and
           heading prior, and with moderate noise (the README's consistency example) and a 0.02 rad
           heading prior, where a Gaussian still holds a turn of the whole world; batch updates:
           sequential ones take 7x as long (about 1 h for the table) and tell the same (measured
           with 10 runs, course noise: 0.7% against 54% in band)
Per choice: the share of steps whose average pose NEES lies in the 95% band of the N-run mean, the
same for NIS, and the average NEES per dof at the last step (its overconfidence: 1 if consistent).
Victoria Park (with gtsam installed): the filter against gtsam's batch optimum (``slamviz compare``:
landmark RMS from the optimum, the mean Mahalanobis distance of that difference under the filter's
own covariance: about 1.25 if consistent), and JCBB's agreement with the file's ids withheld.
The engine's time per step on the loop world (one run, sequential updates), idle and beside
``--load`` busy processes.

Goals: steps in band from about 3% to at least 80% with first-estimate and observability-constrained
Jacobians (course, 0.1 rad; the loop world likewise); Victoria Park's mean Mahalanobis distance from
12 to at most 3, agreement toward 95%, the distance from the optimum not growing. The default
(current) is bit-identical to before (``benchmarks/fingerprint.py``).

    python benchmarks/jacobians.py [--runs 50] [--steps 2000] [--no-victoria-park] [--load 2] [--json]
"""

from __future__ import annotations

import dataclasses
import json
import time

import numpy as np
from busy import benchmark_parser, busy

from slamviz.core.association import AssociationConfig
from slamviz.core.filters import JACOBIANS, FilterConfig
from slamviz.core.models.course import Sigmas
from slamviz.dataset.simulate import Scenario
from slamviz.errors import DivergenceError
from slamviz.studies.montecarlo import monte_carlo

COURSE_PRIOR, SMALL_PRIOR = (0.02, 0.02, 0.1), (0.02, 0.02, 0.02)
MODERATE = Sigmas(sigma_x=0.05, sigma_y=0.02, sigma_alpha=0.01, sigma_beta=0.01, sigma_r=0.05)
GOALS = {"in_band": 0.8, "victoria_park_mean_mahalanobis": 3.0, "victoria_park_agreement": 0.95}


def studies(steps: int) -> dict[str, tuple[Scenario, FilterConfig]]:
    """name -> (world, the filter's configuration) of each Monte Carlo study."""
    course = FilterConfig(initial_pose_sigmas=COURSE_PRIOR, init_cross_cov="exact")
    out = {"course, heading prior 0.1 rad": (Scenario("course", start_sigmas=COURSE_PRIOR), course)}
    for noise, sigmas, prior in (("course", Sigmas(), COURSE_PRIOR), ("moderate", MODERATE, SMALL_PRIOR)):
        config = FilterConfig(sigmas=sigmas, initial_pose_sigmas=prior, init_cross_cov="exact", update="batch")
        scenario = Scenario("loop", steps=steps, sigmas=sigmas, start_sigmas=prior)
        out[f"loop {steps} steps, {noise} noise, heading prior {prior[2]} rad"] = (scenario, config)
    return out


def consistency(scenario: Scenario, config: FilterConfig, runs: int) -> dict[str, dict[str, float]]:
    """Each choice's share of steps in band and its last step's NEES per dof, on the same draws (a
    choice with a run that diverges: the divergence, as the study says it)."""
    out = {}
    for choice in JACOBIANS:
        began = time.perf_counter()
        try:
            result = monte_carlo(scenario, dataclasses.replace(config, jacobians=choice), runs)
        except DivergenceError as exc:
            out[choice] = {"diverged": str(exc), "seconds": time.perf_counter() - began}
            continue
        out[choice] = {
            "nees_in_band": result.nees.fraction_in_band(),
            "nis_in_band": result.nis.fraction_in_band(),
            "final_nees_per_dof": float(result.nees.mean[-1] / 3),
            "seconds": time.perf_counter() - began,
        }
    return out


def victoria_park() -> dict[str, dict[str, float]] | None:
    """Per choice: the comparison with the batch optimum, and JCBB's agreement with the ids withheld."""
    from association import measure

    from slamviz.core.models import family_of
    from slamviz.dataset import load
    from slamviz.errors import SlamvizError
    from slamviz.studies.compare import compare

    try:
        data = load("victoria-park")
    except SlamvizError:
        return None
    out = {}
    for choice in ("current", "first-estimate", "observability-constrained"):  # no truth: no ideal
        config = FilterConfig(initial_pose_sigmas=family_of(data).pose_sigmas, jacobians=choice)
        compared = compare(data, config)
        withheld = measure(data, dataclasses.replace(config, association=AssociationConfig("jcbb")))
        out[choice] = {
            "rms_from_optimum_m": compared.rms,
            "mean_mahalanobis": float(np.mean(compared.errors.mahalanobis)),
            "agreement": withheld["agreement"],
            "precision": withheld["precision"],
            "duplicates": withheld["verdicts"].get("duplicate", 0),
        }
    return out


def time_per_step(steps: int) -> dict[str, float]:
    """Milliseconds per step of one loop run, sequential updates, per choice."""
    from slamviz.core.filters import filter_for
    from slamviz.core.run import run_steps

    data = Scenario("loop", steps=steps, start_sigmas=COURSE_PRIOR).run(0).dataset("loop")
    out = {}
    for choice in JACOBIANS:
        engine = filter_for(data, FilterConfig(initial_pose_sigmas=COURSE_PRIOR, init_cross_cov="exact", jacobians=choice))
        began = time.perf_counter()
        for _ in run_steps(engine, data):
            pass
        out[choice] = 1000 * (time.perf_counter() - began) / (len(data.records) + 1)
    return out


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--runs", type=int, default=50)
    parser.add_argument("--steps", type=int, default=2000, help="the loop world's steps (default 2000)")
    parser.add_argument("--no-victoria-park", action="store_true", help="skip Victoria Park (about a minute)")
    args = parser.parse_args()
    began = time.perf_counter()
    result: dict[str, object] = {"goals": GOALS, "runs": args.runs, "studies": {}}
    for name, (scenario, config) in studies(args.steps).items():
        result["studies"][name] = consistency(scenario, config, args.runs)
    if not args.no_victoria_park:
        result["victoria_park"] = victoria_park()
    timing_steps = min(args.steps, 500)
    result["ms_per_step"] = {"idle": time_per_step(timing_steps)}
    if args.load:
        with busy(args.load):
            result["ms_per_step"][f"load {args.load}"] = time_per_step(timing_steps)
    result["seconds"] = time.perf_counter() - began
    if args.json:
        print(json.dumps(result))
        return
    print(f"{args.runs} Monte Carlo runs per study, the same draws for every choice; "
          f"course noise {Sigmas().as_dict()}, moderate {MODERATE.as_dict()}")
    for name, rows in result["studies"].items():
        print(f"\n{name}")
        print(f"{'jacobians':28s}{'NEES in band':>14s}{'NIS in band':>13s}{'last NEES/dof':>15s}{'seconds':>9s}")
        for choice, r in rows.items():
            if "diverged" in r:
                print(f"{choice:28s}  {r['diverged']}")
                continue
            print(f"{choice:28s}{100 * r['nees_in_band']:13.1f}%{100 * r['nis_in_band']:12.1f}%"
                  f"{r['final_nees_per_dof']:15.2f}{r['seconds']:9.1f}")
    if vp := result.get("victoria_park"):
        print("\nVictoria Park: against gtsam's batch optimum (ids known), and JCBB with the ids withheld")
        print(f"{'jacobians':28s}{'RMS from optimum':>18s}{'mean Mahalanobis':>18s}{'agreement':>11s}{'duplicates':>12s}")
        for choice, r in vp.items():
            print(f"{choice:28s}{r['rms_from_optimum_m']:16.3f} m{r['mean_mahalanobis']:18.2f}"
                  f"{100 * r['agreement']:10.1f}%{r['duplicates']:12d}")
    print(f"\nengine time per step, loop world, {timing_steps} steps, sequential updates (ms):")
    for state, times in result["ms_per_step"].items():
        print(f"  {state:8s} " + ", ".join(f"{c} {t:.3f}" for c, t in times.items()))
    print(f"\ngoals: in band >= {100 * GOALS['in_band']:.0f}% (first-estimate, observability-constrained); Victoria Park "
          f"mean Mahalanobis <= {GOALS['victoria_park_mean_mahalanobis']}, agreement toward {100 * GOALS['victoria_park_agreement']:.0f}%")
    print(f"({result['seconds']:.0f} s in all)")


if __name__ == "__main__":
    main()
