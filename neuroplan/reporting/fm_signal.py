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
    return Rendered("fm_signal", "Does the FM stop the arm where the box is?", markdown, csv, latex)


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


__all__ = ["fm_signal_frame", "render_fm_scale", "render_fm_signal"]
