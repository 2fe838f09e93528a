"""How much of each task's demonstrated joint velocity SCL's 2-D map reconstructs.

    python benchmarks/scl_reconstruction.py [--demos N] [--weights DIR] [--out PNG]

With the committed weights of each task (or those in DIR), on demonstrations
whose seeds training never used (the seeds after the weights' own), the mean
over each demonstration's moving ticks of 1 - ||u - û|| / ||u||, û = Q pinv(Q) u
(1: the stick can command that velocity exactly; 0: nothing of it). Printed
per task (mean, spread over demonstrations, per phase of the policy) with an
untrained network of the same seed for reference, and drawn to
docs/images/scl-reconstruction.png. Needs the ``[train]`` extra (the dataset helpers).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import matplotlib as mpl
import numpy as np

mpl.use("Agg")
import matplotlib.pyplot as plt

from controllers.policies import Demonstration, demonstrate
from controllers.scl.model import TRAINED_TASKS, SCLModel, init_layers, reconstruction, weights_path
from controllers.scl.training import MIN_SPEED_RAD_S

OUT = Path(__file__).resolve().parent.parent / "docs" / "images" / "scl-reconstruction.png"
BINS = 20
"""Bins of a demonstration's duration in the per-tick curves."""


def per_tick(model: SCLModel, demo: Demonstration) -> tuple[np.ndarray, np.ndarray]:
    """The moving ticks' reconstruction and their share of the demonstration's duration."""
    moving = np.linalg.norm(demo.qd, axis=1) >= MIN_SPEED_RAD_S
    scores = reconstruction(model.matrices(demo.q[moving]), demo.qd[moving])
    return scores, (demo.t[moving] - demo.t[0]) / max(demo.t[-1] - demo.t[0], 1e-9)


@dataclass(frozen=True)
class TaskResult:
    seeds: range
    """The held-out demonstrations' seeds."""
    means: np.ndarray
    """Per successful demonstration, its ticks' mean reconstruction."""
    untrained: float
    """The same figure with the untrained network (the weights' init)."""
    failed: list[int]
    curve: np.ndarray
    """(BINS,) the mean reconstruction in each bin of the demonstrations' duration."""
    phases: dict[str, float]
    """The mean reconstruction over the ticks of each of the policy's steps."""


def evaluate(task: str, model: SCLModel, n_demos: int) -> TaskResult:
    first = int(model.meta["demonstration_seeds"][1])
    seeds = range(first, first + n_demos)
    untrained = SCLModel.from_layers(task, init_layers(int(model.meta["seed"])))
    means, reference, failed = [], [], []
    phases: dict[str, list[float]] = {}
    curve_sum, curve_count = np.zeros(BINS), np.zeros(BINS)
    for seed in seeds:
        demo = demonstrate(task, seed)
        if not demo.success:
            failed.append(seed)
            continue
        scores, share = per_tick(model, demo)
        means.append(scores.mean())
        reference.append(per_tick(untrained, demo)[0].mean())
        bins = np.minimum((share * BINS).astype(int), BINS - 1)
        np.add.at(curve_sum, bins, scores)
        np.add.at(curve_count, bins, 1)
        moving = np.linalg.norm(demo.qd, axis=1) >= MIN_SPEED_RAD_S
        for phase, score in zip(np.asarray(demo.phase)[moving], scores, strict=True):
            phases.setdefault(str(phase), []).append(float(score))
    return TaskResult(
        seeds,
        np.array(means),
        float(np.mean(reference)),
        failed,
        curve_sum / np.maximum(curve_count, 1),
        {phase: float(np.mean(values)) for phase, values in phases.items()},
    )


def plot(results: dict[str, TaskResult], out: Path) -> None:
    figure, (bars, curves) = plt.subplots(1, 2, figsize=(10, 4), gridspec_kw={"width_ratios": [1, 1.6]})
    rng = np.random.default_rng(0)
    for i, (task, result) in enumerate(results.items()):
        means = result.means
        bars.bar(i, means.mean(), width=0.6, yerr=means.std(), capsize=6, color=f"C{i}", alpha=0.7)
        bars.scatter(i + rng.uniform(-0.15, 0.15, len(means)), means, color="black", s=8, zorder=3)
        bars.hlines(result.untrained, i - 0.3, i + 0.3, colors="grey", linestyles="dashed")
        centres = (np.arange(BINS) + 0.5) / BINS
        curves.plot(centres, result.curve, marker="o", markersize=3, color=f"C{i}", label=task)
    bars.set_xticks(range(len(results)), list(results))
    bars.set_ylim(0, 1)
    bars.set_ylabel("mean 1 - ‖u - û‖ / ‖u‖")
    bars.set_title("Held-out demonstrations (dots); dashed: untrained")
    curves.set_ylim(0, 1)
    curves.set_xlabel("share of the demonstration's duration")
    curves.set_ylabel("mean 1 - ‖u - û‖ / ‖u‖")
    curves.set_title("Along the demonstration")
    curves.legend()
    figure.suptitle("How much of the demonstrated joint velocity SCL's 2-D map reconstructs")
    figure.tight_layout()
    figure.savefig(out, dpi=120)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--demos", type=int, default=20, help="held-out demonstrations per task")
    parser.add_argument(
        "--weights", type=Path, default=None, help="folder of {task}.npz (default: committed)"
    )
    parser.add_argument("--out", type=Path, default=OUT, help="the figure (PNG)")
    parser.add_argument("--tasks", default=",".join(TRAINED_TASKS), help="comma-separated tasks")
    args = parser.parse_args()
    results = {}
    for task in args.tasks.split(","):
        path = args.weights / f"{task}.npz" if args.weights else weights_path(task)
        model = SCLModel.load(path)
        result = evaluate(task, model, args.demos)
        results[task] = result
        means, seeds = result.means, result.seeds
        print(
            f"{task}: {means.mean():.3f} ± {means.std():.3f} (min {means.min():.3f}, max {means.max():.3f})"
            f" over {len(means)} held-out demonstrations (seeds {seeds.start}..{seeds.stop - 1},"
            f" {len(result.failed)} failed, left out); untrained {result.untrained:.3f};"
            f" weights {model.digest[:12]}"
        )
        print("  per phase: " + ", ".join(f"{phase} {score:.2f}" for phase, score in result.phases.items()))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    plot(results, args.out)
    print(f"figure: {args.out}")


if __name__ == "__main__":
    main()
