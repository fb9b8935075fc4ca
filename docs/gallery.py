"""The gallery (docs/gallery/): every kind of study slamviz records, recorded and rendered by the
same commands a user runs, and the figures that show each study's point, described.

    .venv/bin/python docs/gallery.py            # needs a renderer: apt-get install libvulkan1 mesa-vulkan-drivers

Each study is recorded into a temporary folder and drawn with ``slamviz figures``; the figures
listed in STUDIES are copied to docs/gallery/<study>-<figure>.png and the page
(docs/gallery/README.md) says in one line what each shows. The descriptions were written by
looking at the images; a figure that changes its point must have its line changed too. The
course's 2019+ handout is read from ../shared/data when it is there (the project never copies
it), else that study is left out of the page.
"""

from __future__ import annotations

import shlex
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "gallery"
DATA, TRUTH = ROOT / "data" / "data.txt", ROOT / "data" / "truth.txt"
HANDOUT = ROOT.parent / "shared" / "data" / "course_data_2019.txt"
HANDOUT_TRUTH = "3,6;3,12;7,8;7,14;11,6;11,12"
STUDENT = ROOT / "examples" / "student_ekf_buggy.py"

#: study -> (its commands, with REC for the recording and TMP for its folder; {figure stem: what it shows})
STUDIES: dict[str, tuple[list[list[str]], dict[str, str]]] = {
    "course": ([["play", str(DATA), "--truth", str(TRUTH), "--save", "REC"]], {
        "history-all-past-steps": "The course run (Figures 1-2): magenta predicted and blue updated pose ellipses "
        "shrinking at each update, red initial and green updated landmark ellipses, each gold true landmark visible "
        "beside its estimate, the names beside the ellipses.",
        "p-final": "P at the last step on a signed log scale: every state named on its own row and column, the "
        "pose block and each landmark's block apart, the colour bar's numbers apart and the caption in view.",
        "nis": "NIS per dof on [0, 4] with its 95% band: inside it at most steps, a few steps above its upper line.",
    }),
    "substeps": ([["play", str(DATA), "--substeps", "--save", "REC"]], {
        "current-step": "The same run recorded with every sequential correction on the substep timeline; at the "
        "last step the current pose, its rays and the landmarks.",
        "current-step-substeps": "The first update's six corrections, one per panel (substeps 3-8): each turns "
        "one more landmark green, L0 to L5 in the file's order, and adds its ray from the pose corrected so far.",
    }),
    "handout-sequential": ([["play", str(HANDOUT), "--truth", HANDOUT_TRUTH, "--update", "sequential", "--save", "REC"]], {
        "history-all-past-steps": "The 2019+ handout, sequential update: a pentagon path (the bundled data's is a "
        "hexagon), each gold true landmark beside its estimate.",
    }),
    "handout-batch": ([["play", str(HANDOUT), "--truth", HANDOUT_TRUTH, "--update", "batch", "--save", "REC"]], {
        "history-all-past-steps": "The 2019+ handout, batch update: indistinguishable from the sequential run at this "
        "scale.",
    }),
    "sigma-study": ([["sweep", str(DATA), "--truth", str(TRUTH), "--study", "sigmas", "--save", "REC"]], {
        "sigma-x": "Figures 3-7's sigma_x panel: the three runs in one frame that holds every ellipse; at 0.025 the "
        "blue updated ellipses show over the magenta, at 2.5 the predicted ellipses balloon.",
        "log10-total-landmark-variance-m-2-every-run": "Each sigma's runs in their own plot, blue to orange by "
        "value: only a small sensor noise (sigma_r, sigma_beta) drives the landmark variance down.",
    }),
    "consistency-badly-tuned": ([["consistency", "course", "--runs", "20", "--sigma-x", "0.025", "--sigma-y", "0.01",
                                  "--sigma-alpha", "0.01", "--save", "REC"]], {
        "nees": "A filter told a tenth of the true motion noise: its average NEES per dof climbs to 30-100 while the "
        "95% band stays near 1 at the bottom; the axis follows the data.",
    }),
    "association-clutter": ([["simulate", "grid", "--landmarks", "60", "--steps", "150", "--hide-ids", "--clutter", "1",
                              "--range", "8", "--format", "log", "-o", "TMP/g.log"],
                             ["play", "TMP/g.log", "--save", "REC"]], {
        "history-all-past-steps": "60 landmarks without ids, one clutter return per scan, JCBB, 300 steps: the true "
        "landmarks' T<n> names around the edge where they fit, the map's L<n> names only where they cover no truth "
        "name and no landmark (L35 alone at step 300), no carpet of names. "
        "The interior is a tangle of 300 steps' ellipses: the association itself (pairings, mistakes) does not "
        "show at this scale, which is what the Scan view is for.",
        "scan": "The Scan tab at the last step: a window 10 m either side of the robot (blue ellipse, white heading) that "
        "follows it, with each return's pairing line (turquoise), the gates it was judged against (olive), two "
        "clutter returns that started landmarks (lilac, labelled) and the true landmarks' crosses beside the map's: "
        "the association reads at this scale. No pairing is wrong at this step (a wrong one is a crimson line with a cross).",
    }),
    "city-compressed": ([["simulate", "city", "--landmarks", "2000", "--steps", "400", "--format", "log", "-o", "TMP/c.log"],
                         ["play", "TMP/c.log", "--form", "compressed", "--forget-beyond", "30", "--save", "REC"]], {
        "history-all-past-steps": "A 2000-tree city in the compressed form, forgetting beyond 30 m: the truth's "
        "crosses sized to the trees' spacing, so the explored streets and their ellipses read over them; the teal "
        "region and the forgotten landmarks' rings are too small to make out at this scale.",
    }),
    "victoria-park": ([["play", "victoria-park", "--save", "REC"]], {
        "history-all-past-steps": "Victoria Park, 10300 steps (every 35th pose ellipse): the map's green ellipses "
        "along the park's tracks, the dead reckoning (violet) whole in the frame beside them, the y numbers on the "
        "left edge.",
        "nis": "Each step's NIS drawn as the 2-dof NIS of the same tail probability (a step corrects with one known tree or "
        "two: 2 or 4 dof), so the 95% band is one pair of grey lines; the steps beyond 4 are marked at the top.",
        "correlation-final": "The final correlations of 151 trees, one cell per tree (its x-y block drawn as its "
        "largest |correlation|, so x beside y of opposite signs no longer blends to green): the trees seen together are "
        "strongly correlated (yellow) or anti-correlated (cyan) in blocks; names apart on both axes.",
    }),
    "compare-victoria-park": ([["compare", "victoria-park", "--save", "REC"]], {
        "ekf-white-green-ellipses-batch-optimum-gold-its-marginals-dead-reckoning-violet": "Victoria Park: the EKF's map "
        "(white path and points) against gtsam's batch optimum (gold) on a metric grid, the dead reckoning (violet) far "
        "off; the x numbers every second line (100 m), so that they keep apart at this width.",
    }),
    "student-bug": ([["play", str(DATA), "--truth", str(TRUTH), "--filter", str(STUDENT), "--save", "REC"]], {
        "history-all-past-steps": "A student's update with a bug: the frame holds both runs, the reference's cyan "
        "hexagon beside the student's erratic grey path and its misplaced landmarks.",
        "p-difference-final": "P - reference P at the last step, named and with its colour bar: the student's "
        "covariance is off in every entry, by up to 0.22.",
        "heading-error": "The heading's departure from the reference, in radians on its own axis: none for two "
        "steps, then up to 3 rad.",
    }),
}


def shown(commands: list[list[str]], study: str) -> str:
    """The study's commands as a user types them, from the project's folder."""
    def word(arg: str) -> str:
        arg = arg.replace(str(ROOT) + "/", "").replace(str(ROOT.parent) + "/", "../")
        return arg.replace("REC", f"{study}.rrd").replace("TMP/", "")

    return " && ".join(shlex.join(["slamviz", *map(word, command)]) for command in commands)


def slamviz(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "slamviz", *args], capture_output=True, text=True, cwd=ROOT)


def main() -> int:
    OUT.mkdir(parents=True, exist_ok=True)
    lines = ["# Gallery", "", "Made by `docs/gallery.py`: each study recorded and drawn with `slamviz figures`.", ""]
    for study, (commands, figures) in STUDIES.items():
        if any(str(HANDOUT) in c for command in commands for c in command) and not HANDOUT.is_file():
            print(f"{study}: {HANDOUT} is not here; left out", file=sys.stderr)
            continue
        with tempfile.TemporaryDirectory() as tmp:
            rec = Path(tmp) / f"{study}.rrd"
            for command in commands:
                done = slamviz(*(a.replace("REC", str(rec)).replace("TMP", tmp) for a in command))
                if done.returncode not in (0, 1):  # 1: a student's bug found, the recording written
                    print(f"{study}: {' '.join(command)}: {done.stderr.strip()}", file=sys.stderr)
                    return 2
            drawn = slamviz("figures", str(rec), "-o", str(Path(tmp) / "figures"))
            if drawn.returncode != 0:
                print(f"{study}: figures: {drawn.stderr.strip()}", file=sys.stderr)
                return 2
            lines += [f"## {study}", "", f"`{shown(commands, study)}`", ""]
            for stem, words in figures.items():
                target = OUT / f"{study}-{stem}.png"
                shutil.copy(Path(tmp) / "figures" / f"{stem}.png", target)
                lines += [f"![{study} {stem}]({target.name})", "", words, ""]
        print(f"{study}: {len(figures)} figures", file=sys.stderr)
    (OUT / "README.md").write_text("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
