"""report.html: one self-contained page per result — the summary, the plots, overlay
stills and an interactive 3D view of the motion (plotly, its JavaScript embedded: nothing
is fetched from the network)."""

from __future__ import annotations

import base64
import html
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pfmocap.files import atomic_output


def _data_uri(path: Path) -> str:
    return "data:image/png;base64," + base64.b64encode(path.read_bytes()).decode("ascii")


@dataclass
class Section:
    """A part of the page: a heading, a table (its header and rows), pictures and notes."""

    title: str
    header: list[str] = field(default_factory=list)
    rows: list[list] = field(default_factory=list)
    pictures: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def to_html(self) -> str:
        head = "".join(f"<th>{html.escape(str(h))}</th>" for h in self.header)
        body = "\n".join("<tr>" + "".join(f"<td>{html.escape(str(v))}</td>" for v in row)
                         + "</tr>" for row in self.rows)
        table = f"<table><tr>{head}</tr>\n{body}</table>" if self.rows else ""
        notes = "".join(f"<p>{html.escape(n)}</p>" for n in self.notes)
        return f"<h2>{html.escape(self.title)}</h2>{table}{notes}{_figures(self.pictures)}"


def _figures(pictures: Sequence[Path]) -> str:
    return "\n".join(f'<figure><img src="{_data_uri(p)}" alt="{html.escape(p.name)}">'
                     f"<figcaption>{html.escape(p.name)}</figcaption></figure>"
                     for p in pictures)


def motion_figure(joints: np.ndarray, parents: np.ndarray, fps: float, truth=None):
    """A plotly figure that plays the skeleton's motion (and the truth's, if given)."""
    import plotly.graph_objects as go

    def bones(frame: np.ndarray):
        xs, ys, zs = [], [], []
        for j, p in enumerate(parents):
            if p >= 0:
                for coordinate, values in ((xs, 0), (ys, 1), (zs, 2)):
                    coordinate += [frame[p, values], frame[j, values], None]
        return xs, ys, zs

    def traces(t: int):
        out = []
        for positions, name, colour in ((joints, "tracked", "#d4a000"),
                                        (truth, "truth", "#1f9fd4")):
            if positions is None:
                continue
            x, y, z = bones(positions[t])
            out.append(go.Scatter3d(x=x, y=y, z=z, mode="lines+markers", name=name,
                                    line={"color": colour, "width": 5},
                                    marker={"size": 2, "color": colour}))
        return out

    frames = [go.Frame(data=traces(t), name=str(t)) for t in range(len(joints))]
    everything = joints if truth is None else np.concatenate([joints, truth], axis=1)
    low, high = everything.reshape(-1, 3).min(axis=0), everything.reshape(-1, 3).max(axis=0)
    centre, half = (low + high) / 2, max((high - low).max() / 2, 1.0)
    axis = {k: {"range": [centre[i] - half, centre[i] + half], "title": k}
            for i, k in enumerate("xyz")}
    duration = 1000.0 / fps
    figure = go.Figure(
        data=traces(0), frames=frames,
        layout=go.Layout(
            height=560, margin={"l": 0, "r": 0, "t": 30, "b": 0},
            scene={"xaxis": axis["x"], "yaxis": axis["y"], "zaxis": axis["z"],
                   "aspectmode": "cube"},
            updatemenus=[{"type": "buttons", "showactive": False, "buttons": [
                {"label": "play", "method": "animate",
                 "args": [None, {"frame": {"duration": duration, "redraw": True},
                                 "fromcurrent": True}]},
                {"label": "pause", "method": "animate",
                 "args": [[None], {"frame": {"duration": 0}, "mode": "immediate"}]}]}],
            sliders=[{"steps": [{"label": str(t), "method": "animate",
                                 "args": [[str(t)], {"mode": "immediate",
                                                     "frame": {"duration": 0,
                                                               "redraw": True}}]}
                                for t in range(len(joints))]}]))
    return figure


def write_report(path: str | os.PathLike, title: str, summary: dict, pictures: list[Path],
                 figure, sections: Sequence[Section] = ()) -> Path:
    """Write the page: a summary table, ``sections``, the 3D figure, the pictures (all
    embedded)."""
    rows = "\n".join(f"<tr><th>{html.escape(str(k))}</th><td>{html.escape(str(v))}</td></tr>"
                     for k, v in summary.items())
    parts = "\n".join(section.to_html() for section in sections)
    view = figure.to_html(full_html=False, include_plotlyjs=True, div_id="motion",
                          auto_play=False)
    page = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>
body {{ font-family: sans-serif; margin: 2em; max-width: 1100px; }}
table {{ border-collapse: collapse; }} th, td {{ padding: 0.2em 1em; text-align: left; }}
th {{ background: #eee; }} img {{ max-width: 100%; }} figure {{ margin: 1em 0; }}
</style></head><body>
<h1>{html.escape(title)}</h1>
<h2>Summary</h2><table>{rows}</table>
{parts}
<h2>Motion</h2>{view}
<h2>Pictures</h2>{_figures(pictures)}
</body></html>
"""
    path = Path(path)
    with atomic_output(path) as temporary:
        temporary.write_text(page, encoding="utf-8")
    return path


def iou_section(figures: dict, plot: Path | None = None) -> Section:
    """The mask agreement part of the page from :func:`pfmocap.checks.iou_figures`: a row a
    camera (the left-out one marked as the cross-view figure), the overall row, the plot."""
    left_out = figures["left_out_camera"]

    def cells(summary: dict) -> list:
        if summary["frames"] == 0:
            return ["–", "–", "–", "0", "0"]
        return [f"{summary['mean']:.3f}", f"{summary['median']:.3f}", f"{summary['min']:.3f}",
                str(summary["frames_below"]), str(summary["frames"])]

    rows = [[camera, "left out: cross-view" if camera == left_out else "tracked",
             *cells(summary)] for camera, summary in figures["per_camera"].items()]
    rows.append(["all tracked" if left_out else "all", "", *cells(figures["overall"])])
    rows += [[camera, "tracked without it: cross-view", *cells(summary)]
             for camera, summary in (figures["cross_view"] or {}).items() if camera != left_out]
    return Section("Mask agreement (no truth needed)",
                   ["camera", "role", "mean IoU", "median", "min",
                    f"frames < {figures['threshold']:g}", "frames measured"], rows,
                   [plot] if plot is not None else [],
                   ["The tracked body's silhouette in each camera against the session's "
                    "mask, intersection over union per frame."] + figures["notes"])


def keypoint_section(reprojection: dict, triangulated: dict | None) -> Section:
    """The keypoint checks of the page (:func:`pfmocap.checks.keypoint_reprojection` and
    :func:`pfmocap.checks.keypoint_triangulation`): a row a joint, the 2D median and p90
    in pixels, the 3D median and p90 in mm, then the limbs' and the overall rows."""
    def cells(row: dict | None, unit: str) -> list[str]:
        if not row or not row["compared"]:
            return ["–", "–", "0"]
        return [f"{row[f'median_{unit}']:.1f}", f"{row[f'p90_{unit}']:.1f}",
                str(row["compared"])]

    joints = triangulated["per_joint"] if triangulated else {}
    landmarks = triangulated["landmarks"]["per_joint"] if triangulated else {}
    names = list(dict.fromkeys([*reprojection["per_joint"], *joints]))
    rows = [[joint, *cells(reprojection["per_joint"].get(joint), "px"),
             *cells(joints.get(joint), "mm")[:2], *cells(landmarks.get(joint), "mm")]
            for joint in names]
    if triangulated:
        rows.append(["limbs (elbows, wrists, knees, ankles)", "", "", "",
                     *cells(triangulated["limbs"], "mm")[:2],
                     *cells(triangulated["landmarks"]["limbs"], "mm")])
    rows.append(["all", *cells(reprojection["overall"], "px"),
                 *cells(triangulated["overall"] if triangulated else None, "mm")[:2],
                 *cells(triangulated["landmarks"]["overall"] if triangulated else None, "mm")])
    views = triangulated["min_views"] if triangulated else 3
    return Section("Keypoints (no truth needed)",
                   ["joint", "2D median (px)", "2D p90 (px)", "seen", "3D joints median (mm)",
                    "3D joints p90 (mm)", "3D landmarks median (mm)", "3D landmarks p90 (mm)",
                    "frames"], rows, [],
                   ["2D: the tracked joints projected into each camera against the detector's "
                    "keypoints. 3D: against the joints triangulated from the keypoints of "
                    f"{views} or more cameras that agree, the tracked joints, and the tracked "
                    "body's landmarks (its joints moved by where the detector puts them, "
                    "learnt on renders with truth: the ankles' ~4 cm up the shin). The "
                    "detector errs too, so these bound the error rather than measure it."])
