"""The autocamera against a scope that holds still and against a camera assistant: every measure, per path.

Three cameras on the same instrument paths, all through the live pipeline
(:func:`~telemanip.tasks.instrument_task.score_instruments`):

* ``auto``: the autocamera in the engine's loop;
* ``manual``: a scope path a camera assistant's hand would record (:func:`assistant_camera_csv`):
  the assistant watches the picture; when the tools' midpoint has been more than
  :data:`ASSISTANT_TRIGGER` from its centre for a reaction time (:data:`ASSISTANT_REACTION_S`), they
  recentre it at the current viewing distance with one minimum-jerk move at :data:`ASSISTANT_SPEED`
  peak. No zoom and no roll: a hand steering a scope through the master rarely does either. It is a
  model of an assistant, stated as such, not a person's recording;
* ``still``: the scope set once on the start view (:func:`~telemanip.tasks.instrument_task.overview_tip`).

And the autocamera with each of its changes to the published rule turned off (the ablation). The
autocamera runs on the shipped and :data:`GENERATED_SEEDS`'s paths; the others on the shipped ones.
``python -m telemanip.studies.camera_comparison docs/autocamera.json`` runs it all (the shipped paths,
:data:`GENERATED_SEEDS`) on the two cores, with progress lines (about 30 min here);
``python -m telemanip.studies.camera_comparison --table docs/autocamera.json`` prints the tables of
docs/autocamera.md.
"""

import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from telemanip.autocamera.rule import AutoCameraSettings, picture_coordinates
from telemanip.engine.master import MasterLimits
from telemanip.engine.session import RECORD_RATE_HZ
from telemanip.sim.trajectory import PathTrajectory, minimum_jerk
from telemanip.tasks.bimanual_path import SHIPPED_SEEDS, BimanualPath, bimanual_task_csv, shipped_bimanual_paths
from telemanip.tasks.instrument_task import overview_tip, score_instruments

#: The assistant recentres when the midpoint is this far from the centre [fraction of the half height].
ASSISTANT_TRIGGER = 0.35
#: ... for this long first [s] (a camera assistant's reaction to a drifting view).
ASSISTANT_REACTION_S = 0.6
#: Peak speed of the assistant's moves [m/s].
ASSISTANT_SPEED = 0.025
#: Viewing distances the assistant keeps [m].
ASSISTANT_DISTANCE = (0.04, 0.11)
#: Seeds of the generated paths the comparison adds to the shipped ones.
GENERATED_SEEDS = tuple(range(100, 120))
#: The autocamera's changes, each turned off in one ablation run.
ABLATIONS = {
    "no hysteresis": {"hysteresis": False},
    "no edge zoom": {"edge_zoom": False},
    "no calm path": {"calm_path": False},
    "no levelling": {"level_horizon": False},
}


def assistant_camera_csv(path: BimanualPath, limits: MasterLimits | None = None, fov_deg: float = 70.0) -> str:
    """The scope path a modelled camera assistant records while the tools follow ``path``: ``t,x,y,z`` [s, m]."""
    limits = limits or MasterLimits()
    tip = overview_tip(path, limits, fov_deg)
    move = None  # (start time, from, to, duration)
    drift_since = None
    lines = ["t,x,y,z"]
    for k in range(int(np.ceil((path.duration + 1.0) * RECORD_RATE_HZ)) + 1):
        t = k / RECORD_RATE_HZ
        if move is not None:
            t0, start, goal, duration = move
            tip = start + minimum_jerk(min(1.0, (t - t0) / duration))[0] * (goal - start)
            if t - t0 >= duration:
                move = None
        left, right = path.sample(t)
        midpoint = 0.5 * (left + right)
        shaft = tip / np.linalg.norm(tip)
        rotation = _frame_along(shaft)
        seen = picture_coordinates(tip, rotation, midpoint[None], fov_deg)[0]
        off = np.hypot(seen[0], seen[1]) if seen[2] > 0.0 else np.inf
        if move is None and off > ASSISTANT_TRIGGER:
            drift_since = t if drift_since is None else drift_since
            if t - drift_since >= ASSISTANT_REACTION_S:
                distance = float(np.clip(seen[2], *ASSISTANT_DISTANCE)) if seen[2] > 0 else ASSISTANT_DISTANCE[0]
                goal, _ = limits.apply(midpoint - distance * midpoint / np.linalg.norm(midpoint))
                duration = max(0.5, 1.875 * float(np.linalg.norm(goal - tip)) / ASSISTANT_SPEED)
                move, drift_since = (t, tip.copy(), goal, duration), None
        elif off <= ASSISTANT_TRIGGER:
            drift_since = None
        lines.append(f"{t:.4f},{tip[0]:.7f},{tip[1]:.7f},{tip[2]:.7f}")
    return "\n".join(lines) + "\n"


def _frame_along(shaft: np.ndarray) -> np.ndarray:
    """Any frame with z along ``shaft`` (only the midpoint's distance from the centre is read)."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(shaft[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, shaft)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(shaft, x), shaft])


def _paths() -> dict[str, str]:
    """Every path of the comparison by name: the shipped files' texts, then the generated ones'."""
    texts = {name: Path(file).read_text() for name, file in shipped_bimanual_paths().items()}
    for seed in GENERATED_SEEDS:
        texts[f"seed {seed}"] = bimanual_task_csv(seed)
    return texts


def _run(job: tuple[str, str, str, dict]) -> dict:
    name, text, camera, changes = job
    path = BimanualPath.from_text(text, name)
    scope = None
    if camera == "manual":
        scope = PathTrajectory.from_text(assistant_camera_csv(path), f"assistant camera on {name}")
    settings = replace(AutoCameraSettings(), **changes) if changes else None
    score = score_instruments(path, "auto" if camera.startswith("auto") else "manual", scope, settings=settings)
    return {"path": name, **score.to_dict(), "camera": camera}  # the job's label, not the score's mode


def compare(out: Path, workers: int = 2, compared_paths: int = len(SHIPPED_SEEDS)) -> list[dict]:
    """Run the comparison and the ablation; write their rows as JSON to ``out``.

    The autocamera runs on every path (the shipped and the generated ones); the assistant, the still
    scope and the ablation on the first ``compared_paths`` (the shipped ones).

    Args:
        out: the JSON file.
        workers: processes (one trial each).
        compared_paths: how many of the paths (the shipped ones first) the other cameras run on.
    """
    texts = _paths()
    jobs = [(name, text, "auto", {}) for name, text in texts.items()]
    for name, text in list(texts.items())[:compared_paths]:
        jobs += [(name, text, camera, {}) for camera in ("manual", "still")]
        jobs += [(name, text, f"auto, {label}", changes) for label, changes in ABLATIONS.items()]
    rows, start = [], time.monotonic()
    with ProcessPoolExecutor(workers) as pool:
        for row in pool.map(_run, jobs):
            rows.append(row)
            print(
                f"[{time.monotonic() - start:5.0f} s] {len(rows)}/{len(jobs)} {row['path']}, {row['camera']}: "
                f"in view {100 * row['tools_in_view_fraction']:.1f} %",
                flush=True,
            )
    out.write_text(json.dumps({"shipped_seeds": SHIPPED_SEEDS, "rows": rows}, indent=1) + "\n")
    return rows


#: The table's columns: (key, heading, format).
COLUMNS = (
    ("tools_in_view_fraction", "tools in view [%]", lambda v: f"{100 * v:.1f}"),
    ("worst_out_of_view_s", "longest out [s]", lambda v: f"{v:.2f}"),
    ("midpoint_centred_fraction", "midpoint centred [%]", lambda v: f"{100 * v:.1f}"),
    ("camera_moves", "camera moves", lambda v: f"{v:d}"),
    ("camera_path_mm", "camera path [mm]", lambda v: f"{v:.0f}"),
    ("horizon_tilt_deg_mean", "tilt mean [deg]", lambda v: f"{v:.1f}"),
    ("horizon_tilt_deg_max", "tilt max [deg]", lambda v: f"{v:.1f}"),
    ("max_rcm_error_mm", "max RCM [mm]", lambda v: f"{v:.3f}"),
    ("min_instrument_clearance_mm", "tools' nearest tissue [mm]", lambda v: f"{v:.1f}"),
    ("camera_refusals", "refusals", lambda v: f"{v:d}"),
)


def format_tables(rows: list[dict]) -> str:
    """Markdown: the shipped paths, every camera; each camera's summary over all paths; the ablation."""
    header = "| path | camera | " + " | ".join(h for _, h, _ in COLUMNS) + " |"
    rule = "|" + "---|" * (len(COLUMNS) + 2)

    def line(label: str, camera: str, row: dict) -> str:
        return f"| {label} | {camera} | " + " | ".join(f(row[k]) for k, _, f in COLUMNS) + " |"

    shipped = [r for r in rows if r["path"].startswith("bimanual_") and "," not in r["camera"]]
    out = ["**The shipped paths**", "", header, rule] + [line(r["path"], r["camera"], r) for r in shipped]
    out += ["", "**The autocamera on every path (3 shipped, 20 generated): median and worst**", "", header, rule]
    for camera in ("auto",):
        chosen = [r for r in rows if r["camera"] == camera]
        if not chosen:
            continue
        median = {k: float(np.median([r[k] for r in chosen])) for k, _, _ in COLUMNS}
        median["camera_moves"] = int(round(median["camera_moves"]))
        median["camera_refusals"] = int(round(median["camera_refusals"]))
        worst = min(chosen, key=lambda r: r["tools_in_view_fraction"])
        out.append(line(f"median of {len(chosen)}", camera, median))
        out.append(line(f"worst: {worst['path']}", camera, worst))
    ablated = [r for r in rows if r["camera"].startswith("auto")]
    paths = sorted({r["path"] for r in rows if "," in r["camera"]})
    if paths:
        out += ["", f"**The autocamera's changes, each turned off ({len(paths)} paths: median, worst)**", ""]
        out += [header, rule]
        for camera in ["auto"] + [f"auto, {label}" for label in ABLATIONS]:
            chosen = [r for r in ablated if r["camera"] == camera and r["path"] in paths]
            median = {k: float(np.median([r[k] for r in chosen])) for k, _, _ in COLUMNS}
            median["camera_moves"] = int(round(median["camera_moves"]))
            median["camera_refusals"] = int(round(median["camera_refusals"]))
            worst = min(chosen, key=lambda r: r["tools_in_view_fraction"])
            out.append(line("median", camera, median))
            out.append(line(f"worst: {worst['path']}", camera, worst))
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    if sys.argv[1] == "--table":
        print(format_tables(json.loads(Path(sys.argv[2]).read_text())["rows"]), end="")
    else:
        compare(Path(sys.argv[1]))
