"""The FM-signal table, from ``reports/metrics/fm_signal.json`` (:mod:`neuroplan.evaluation.fm_signal`).

Two small tables in one: what the FM makes of blocked joints, and what the rectification and the
collision head make of straight lines through the box against the simulator.
"""

from __future__ import annotations

import pandas as pd

from neuroplan.reporting.tables import Rendered, _md_table, fmt, tex_escape

_JOINT_ROWS = (
    ("blocked", "blocked joints of colliding transitions"),
    ("free_in_colliding", "freely moving joints of colliding transitions"),
    ("non_colliding", "moving joints of non-colliding transitions"),
)
_LINE_ROWS = (
    ("colliding_lines", "lines that collide (through the box)"),
    ("free_lines", "lines that do not"),
)


def _tabular(head: list[str], body: list[list[str]]) -> str:
    """A LaTeX tabular: the first column left-aligned, the rest right-aligned."""
    cells = [" & ".join(tex_escape(c).replace("θ", r"$\theta$") for c in r) for r in [head, *body]]
    rows = " \\\\\n".join(cells[1:])
    spec = "l" + "r" * (len(head) - 1)
    return f"\\begin{{tabular}}{{{spec}}}\n{cells[0]} \\\\\n\\hline\n{rows} \\\\\n\\end{{tabular}}\n"


def fm_signal_frame(metrics: dict) -> pd.DataFrame:
    """One row per measured group: ``table, row, n`` and the group's numbers (NaN where absent)."""
    rows = [{"table": "blocked_joints", "row": k, **metrics["blocked_joints"][k]} for k, _ in _JOINT_ROWS]
    rows += [{"table": "lines", "row": k, **metrics["lines"][k]} for k, _ in _LINE_ROWS]
    return pd.DataFrame(rows)


def render_fm_signal(metrics: dict) -> Rendered:
    """Markdown/CSV/LaTeX of both parts; the collision head's mean probabilities under the first."""
    joints = metrics["blocked_joints"]
    head1 = [
        "Joint entries (FM/IM test set)",
        "n",
        "FM θ error (rad)",
        "naive θ+a−θ' error (rad)",
        "explained",
    ]
    body1 = [
        [
            label,
            str(joints[k]["n"]),
            fmt(joints[k]["fm_mae"], ".4f"),
            fmt(joints[k]["naive_mae"], ".4f"),
            fmt(joints[k]["explained"], ".2f"),
        ]
        for k, label in _JOINT_ROWS
    ]
    lines = metrics["lines"]
    head2 = [
        "Straight lines (TM test set, obstacle)",
        "n",
        "EE off the line: executed (m)",
        "rectified (m)",
        "rectified θ off (rad)",
        "p_col line",
        "p_col expert",
        "line above expert",
    ]
    body2 = [
        [
            label,
            str(lines[k]["n"]),
            fmt(lines[k]["dev_executed"], ".4f"),
            fmt(lines[k]["dev_rectified"], ".4f"),
            fmt(lines[k]["theta_rectified"], ".3f"),
            fmt(lines[k]["p_line"], ".3f"),
            fmt(lines[k]["p_expert"], ".3f"),
            fmt(lines[k]["through_above_beside"], ".2f"),
        ]
        for k, label in _LINE_ROWS
    ]
    col = joints.get("collision_p")
    head_note = (
        f"\nCollision head on the FM/IM test set: mean probability {col['collided']:.3f} on colliding "
        f"transitions, {col['not_collided']:.3f} on the others.\n"
        if col
        else ""
    )
    markdown = (
        _md_table(head1, body1, "l" + "r" * (len(head1) - 1))
        + head_note
        + "\n"
        + _md_table(head2, body2, "l" + "r" * (len(head2) - 1))
    )
    csv = fm_signal_frame(metrics).to_csv(index=False, float_format="%.6g")

    latex = _tabular(head1, body1) + "\n" + _tabular(head2, body2)
    extra = candidate_tables(metrics)
    if extra:
        markdown += "\n" + "\n".join(_md_table(h, b, "l" + "r" * (len(h) - 1)) for h, b in extra)
        markdown += calibration_lines(metrics.get("calibration", {}))
        latex += "".join("\n" + _tabular(h, b) for h, b in extra)
    return Rendered("fm_signal", "Does the FM stop the arm where the box is?", markdown, csv, latex)


def _suffixes(lines: dict, stem: str) -> list[str]:
    """Candidate names that ``lines`` holds a ``<stem>__<name>`` key for, in order of appearance."""
    keys = lines["colliding_lines"]
    return [k.split("__", 1)[1] for k in keys if k.startswith(f"{stem}__")]


def _expert_mean(lines: dict, key: str) -> float:
    """Mean of ``key`` over all setups (both line groups, weighted by their counts)."""
    groups = [lines[g] for g in ("colliding_lines", "free_lines") if lines[g]["n"]]
    num = sum(g["n"] * g.get(key, float("nan")) for g in groups)
    n = sum(g["n"] for g in groups)
    return num / n if n else float("nan")


def candidate_tables(metrics: dict) -> list[tuple[list[str], list[list[str]]]]:
    """The issue-27 candidates: rectifications (EE and θ offsets of free and colliding lines beside
    the simulator's) and collision heads (max probability along expert paths and along lines);
    empty when the metrics hold none."""
    lines = metrics["lines"]
    col, free = lines["colliding_lines"], lines["free_lines"]
    modes, heads = _suffixes(lines, "dev_rectified"), _suffixes(lines, "p_line")
    out = []
    if modes:
        head = ["Rectified target (candidate)", "EE off, free lines (m)", "EE off, colliding (m)"]
        head += ["θ off, free (rad)", "θ off, colliding (rad)"]
        body = [
            ["simulator (Cfg execution)", fmt(free["dev_executed"], ".4f"), fmt(col["dev_executed"], ".4f")]
        ]
        body[0] += ["--", "--"]
        for name, sfx in [("recursive (paper)", ""), *((m, f"__{m}") for m in modes)]:
            body.append(
                [name]
                + [fmt(g[f"dev_rectified{sfx}"], ".4f") for g in (free, col)]
                + [fmt(g[f"theta_rectified{sfx}"], ".3f") for g in (free, col)]
            )
        out.append((head, body))
    if heads:
        head = ["Collision head (candidate)", "p_col max, expert paths", "p_col max, colliding lines"]
        head += ["p_col max, free lines", "colliding line above its expert"]
        body = []
        for name, sfx in [("FM head", ""), *((h, f"__{h}") for h in heads)]:
            body.append(
                [name, fmt(_expert_mean(lines, f"p_expert{sfx}"), ".3f")]
                + [fmt(g[f"p_line{sfx}"], ".3f") for g in (col, free)]
                + [fmt(col[f"through_above_beside{sfx}"], ".2f")]
            )
        out.append((head, body))
    return out


def calibration_lines(calibration: dict) -> str:
    """Markdown: per head and label, its reliability curve as ``mean p → observed rate (n)`` per bin."""
    if not calibration:
        return ""
    text = "\nReliability on the FM/IM test set (per bin of predicted p: mean p → observed rate, rows):\n\n"
    for head, by_label in calibration.items():
        for label, bins in by_label.items():
            cells = [f"{b['mean_p']:.2f}→{b['rate']:.2f} ({b['n']})" for b in bins if b["n"]]
            text += f"- {head} vs `{label}`: " + ", ".join(cells) + "\n"
    return text


def render_fm_scale(runs: list[dict]) -> Rendered:
    """One row per FM/IM data scale (``runs``: fm_signal metrics with their ``data`` counts)."""
    runs = sorted(runs, key=lambda r: r["data"]["fm"]["samples"])
    head = [
        "FM / IM transitions",
        "blocked: explained",
        "rectified EE off, free lines (m)",
        "rectified EE off, colliding lines (m)",
        "executed EE off, colliding lines (m)",
        "p_col colliding / other transitions",
    ]
    body = []
    for r in runs:
        lines, col = r["lines"], r["blocked_joints"].get("collision_p")
        body.append(
            [
                f"{r['data']['fm']['samples']:,} / {r['data']['im']['samples']:,}",
                fmt(r["blocked_joints"]["blocked"]["explained"], ".2f"),
                fmt(lines["free_lines"]["dev_rectified"], ".4f"),
                fmt(lines["colliding_lines"]["dev_rectified"], ".4f"),
                fmt(lines["colliding_lines"]["dev_executed"], ".4f"),
                f"{col['collided']:.3f} / {col['not_collided']:.3f}" if col else "--",
            ]
        )
    csv = pd.DataFrame(
        [
            {
                "fm_samples": r["data"]["fm"]["samples"],
                "im_samples": r["data"]["im"]["samples"],
                "blocked_explained": r["blocked_joints"]["blocked"]["explained"],
                "free_dev_rectified": r["lines"]["free_lines"]["dev_rectified"],
                "colliding_dev_rectified": r["lines"]["colliding_lines"]["dev_rectified"],
                "colliding_dev_executed": r["lines"]["colliding_lines"]["dev_executed"],
            }
            for r in runs
        ]
    ).to_csv(index=False, float_format="%.6g")
    latex = _tabular(head, body)
    markdown = _md_table(head, body, "l" + "r" * (len(head) - 1))
    return Rendered("fm_scale", "The FM signal against FM/IM data scale", markdown, csv, latex)


__all__ = ["calibration_lines", "candidate_tables", "fm_signal_frame", "render_fm_scale", "render_fm_signal"]
