"""One self-contained HTML page about a georeferenced batch.

Figures (matplotlib, embedded as base64 PNG, so the page is one file):
footprints over the orthorectified frames; per frame, the residual vectors
of every match with the predicted error ellipse of each landmark (the pose
covariance of RANSAC/LD propagated to the image, plus the match's own
expected error); consensus sizes and standard deviations per frame; the
pycolmap comparison when the batch ran with ``--compare-colmap``. Every frame
of the manifest gets a section (``id="frame-<name>"``), failed ones with
their reason. A small script counts the decoded figures into
``#render-check`` so a headless browser can confirm the page rendered.

References
----------
Fischler & Bolles (1981), Sec. IV.A step (4) (error ellipses in the image
plane from the camera's error estimate) and Sec. IV.E (the standard
deviations of the camera parameters).
"""

from __future__ import annotations

import base64
import html
import io
import json
from pathlib import Path

import numpy as np

from aerial_ldp.io.jsonfile import read_json
from aerial_ldp.camera import Pose
from aerial_ldp.errors import DataFileError
from aerial_ldp.io.atomic import write_text
from aerial_ldp.io.result_json import FrameRecord, read_record

__all__ = ["build_report", "image_covariances", "REPORT_NAME"]

REPORT_NAME = "report.html"
_ELLIPSE_K = 3.0  # ellipses drawn at 3 sigma


def image_covariances(pose: Pose, camera, points_world, covariance, sigma_px=None) -> np.ndarray:
    """(N, 2, 2) predicted pixel covariance of each landmark.

    The pose covariance (X, Y, Z, then the rotation vector of a left
    perturbation of cam_from_world, as ``LDResult.covariance``) propagated
    through the projection by a numerical Jacobian, plus ``sigma_px**2 I``.
    """
    from scipy.spatial.transform import Rotation

    X = np.asarray(points_world, float).reshape(-1, 3)
    cov = np.asarray(covariance, float).reshape(6, 6)
    uv0 = camera.project(X, pose)
    J = np.zeros((len(X), 2, 6))
    for k in range(6):
        eps = 1e-3 if k < 3 else 1e-6
        d = np.zeros(6)
        d[k] = eps
        R = Rotation.from_rotvec(d[3:]).as_matrix() @ pose.R
        p = Pose.from_center(R, pose.center + d[:3])
        J[:, :, k] = (camera.project(X, p) - uv0) / eps
    out = J @ cov @ J.transpose(0, 2, 1)
    if sigma_px is not None:
        s = np.asarray(sigma_px, float).reshape(-1)
        out = out + (s**2)[:, None, None] * np.eye(2)
    return out


def _png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=80, bbox_inches="tight")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _img(b64: str, alt: str) -> str:
    return f'<img class="fig" alt="{html.escape(alt)}" src="data:image/png;base64,{b64}">'


def _fig_footprints(out: Path, records: list[FrameRecord], max_orthos: int = 300) -> str | None:
    import matplotlib.pyplot as plt

    from aerial_ldp.io.raster import read_preview

    ok = [r for r in records if r.ok]
    if not ok:
        return None
    fig, ax = plt.subplots(figsize=(11, 6))
    for r in ok[:max_orthos]:
        path = out / r.outputs.get("ortho", "")
        if "ortho" in r.outputs and path.exists():
            band, valid, (left, bottom, right, top) = read_preview(path, what="ortho")
            ax.imshow(np.ma.masked_where(~valid, band), cmap="gray", vmin=0, vmax=255,
                      extent=(left, right, bottom, top), interpolation="nearest")
    for r in ok:
        fp = out / r.outputs.get("footprint", "")
        if "footprint" in r.outputs and fp.exists():
            pts = np.array(json.loads(fp.read_text())["properties"]["coordinates_crs"])
            ring = np.vstack([pts, pts[:1]])
            ax.plot(ring[:, 0], ring[:, 1], "-", lw=1.2)
        c = r.center["crs"]
        ax.plot(c[0], c[1], "k^", ms=5)
        ax.annotate(r.frame, (c[0], c[1]), fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.set_aspect("equal")
    ax.set_xlabel(f"x ({ok[0].crs}) m")
    ax.set_ylabel("y m")
    ax.set_title("Footprints over the orthorectified frames (triangles: camera centres)")
    ax.ticklabel_format(useOffset=False, style="plain")
    return _png(fig)


def _fig_residuals(r: FrameRecord) -> str:
    import matplotlib.pyplot as plt
    from matplotlib.patches import Ellipse

    cam = r.camera_model()
    uv = np.array([m.pixel for m in r.matches]).reshape(-1, 2)
    res = np.array([m.residual_px for m in r.matches]).reshape(-1, 2)
    cons = np.array([m.consensus for m in r.matches], bool)
    fig, ax = plt.subplots(figsize=(5, 5))
    covs = None
    if r.covariance is not None and len(uv):
        X = np.array([m.point_enu for m in r.matches])
        sig = np.array([m.sigma_px for m in r.matches])
        covs = image_covariances(r.pose_enu(), cam, X, r.covariance, sig)
        semi = _ELLIPSE_K * np.sqrt(np.maximum(np.linalg.eigvalsh(covs)[:, 1], 0))
        typical = float(np.median(semi[cons])) if cons.any() else float(np.median(semi))
    else:
        cres = res[cons]
        typical = float(np.median(np.hypot(*cres.T))) if len(cres) else 1.0
    # one scale for vectors and ellipses: a typical ellipse spans ~3 % of the frame
    scale = 0.03 * cam.width / max(typical, 1e-3)
    if covs is not None:
        for p, c, k in zip(uv, covs, cons, strict=True):
            w, v = np.linalg.eigh(c)
            w = np.sqrt(np.maximum(w, 0)) * _ELLIPSE_K * scale
            ang = np.degrees(np.arctan2(v[1, 1], v[0, 1]))
            ax.add_patch(Ellipse(p, 2 * w[1], 2 * w[0], angle=ang, fill=False, lw=0.6,
                                 color="tab:blue" if k else "0.7"))
    ax.quiver(uv[cons, 0], uv[cons, 1], res[cons, 0] * scale, res[cons, 1] * scale,
              angles="xy", scale_units="xy", scale=1, color="tab:blue", width=0.004,
              label="consensus")
    ax.plot(uv[~cons, 0], uv[~cons, 1], "x", color="tab:red", ms=4, label="rejected")
    ax.set_xlim(0, cam.width)
    ax.set_ylim(cam.height, 0)
    ax.set_aspect("equal")
    ax.set_title(f"{r.frame}: measured minus predicted, x{scale:.0f}; "
                 f"{_ELLIPSE_K:.0f}-sigma ellipses", fontsize=9)
    ax.legend(loc="lower right", fontsize=7)
    return _png(fig)


def _fig_consensus(records: list[FrameRecord]) -> str | None:
    import matplotlib.pyplot as plt

    ok = [r for r in records if r.ok]
    if not ok:
        return None
    names = [r.frame for r in ok]
    x = np.arange(len(ok))
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.2))
    axes[0].bar(x - 0.2, [len(r.matches) for r in ok], 0.4, label="matches")
    axes[0].bar(x + 0.2, [len(r.consensus_ids) for r in ok], 0.4, label="consensus")
    axes[0].set_title("Matches and final consensus")
    axes[0].legend(fontsize=7)
    for ax, keys, unit in ((axes[1], ("X", "Y", "Z"), "m"),
                           (axes[2], ("heading", "pitch", "roll"), "deg")):
        for j, k in enumerate(keys):
            ax.bar(x + (j - 1) * 0.27, [(r.std or {}).get(k) or 0.0 for r in ok], 0.27, label=k)
        ax.set_title(f"Standard deviations ({unit})")
        ax.legend(fontsize=7)
    for ax in axes:
        ax.set_xticks(x, names, rotation=60, fontsize=7)
    return _png(fig)


def _fig_compare(rows) -> str | None:
    import matplotlib.pyplot as plt

    if not rows:
        return None
    names = [r.frame for r in rows]
    x = np.arange(len(rows))
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.2))
    have_truth = any(r.ld_position_error_m is not None for r in rows)
    if have_truth:
        axes[0].bar(x - 0.2, [r.ld_position_error_m or 0 for r in rows], 0.4, label="RANSAC/LD")
        axes[0].bar(x + 0.2, [r.colmap_position_error_m or 0 for r in rows], 0.4, label="pycolmap")
        axes[0].set_title("Position error against the truth (m)")
        axes[1].bar(x - 0.2, [r.ld_rotation_error_deg or 0 for r in rows], 0.4, label="RANSAC/LD")
        axes[1].bar(x + 0.2, [r.colmap_rotation_error_deg or 0 for r in rows], 0.4, label="pycolmap")
        axes[1].set_title("Rotation error against the truth (deg)")
    else:
        axes[0].bar(x, [r.position_diff_m or 0 for r in rows])
        axes[0].set_title("Position difference RANSAC/LD - pycolmap (m)")
        axes[1].bar(x, [r.jaccard or 0 for r in rows])
        axes[1].set_title("Inlier agreement (Jaccard)")
    for ax in axes:
        ax.set_xticks(x, names, rotation=60, fontsize=7)
        if have_truth:
            ax.legend(fontsize=7)
    return _png(fig)


def _legs(records) -> list[tuple]:
    """Geodesic distance and azimuth (GeographicLib) from the previous solved frame."""
    from aerial_ldp.geo.geodesy import inverse

    out, prev = [], None
    for r in records:
        if r is None or not r.ok:
            out.append((None, None))
            continue
        ll = r.center["lon_lat_h"][:2]
        if prev is None:
            out.append((None, None))
        else:
            line = inverse([prev], [ll])
            out.append((float(line.distance_m[0]), float(line.azimuth1_deg[0])))
        prev = ll
    return out


def _fmt(v, nd=3) -> str:
    if v is None:
        return "-"
    if isinstance(v, float):
        return f"{v:.{nd}f}"
    return html.escape(str(v))


_CSS = """body{font-family:sans-serif;margin:1.5em;max-width:1200px}
table{border-collapse:collapse;font-size:12px}td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}
th{background:#eee}.failed{color:#b00}.warned{color:#a60}.fig{max-width:100%}section.frame{border-top:1px solid #ddd;
margin-top:1em;padding-top:.5em}code{background:#f4f4f4}"""

_SCRIPT = """<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.querySelectorAll('img.fig'));
  var ok = imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  var frames = document.querySelectorAll('section.frame').length;
  document.getElementById('render-check').textContent =
    'rendered: frames=' + frames + ' images=' + ok + '/' + imgs.length;
});
</script>"""


def build_report(out_dir, path=None, *, max_figures: int = 300) -> Path:
    """Write ``report.html`` for the batch in ``out_dir``; returns its path.

    Every frame gets a section; the first ``max_figures`` solved frames also
    get their residual figure and their ortho under the footprints, so that a
    batch of thousands still gives a page a browser opens.

    Raises
    ------
    DataFileError
        ``out_dir`` holds no manifest (not a ``georef`` output directory).
    """
    import matplotlib

    matplotlib.use("Agg")
    out = Path(out_dir)
    manifest_path = out / "manifest.json"
    manifest = read_json(manifest_path,
                         "`{out}` has no manifest.json: run `aerial-ldp georef` first",
                         "`{path}` cannot be read: {error}", out=out)
    entries = manifest.get("frames", [])
    records: list[FrameRecord] = []
    by_name: dict[str, FrameRecord] = {}
    for e in entries:
        res = out / e.get("outputs", {}).get("result", f"frames/{e['frame']}.json")
        if res.exists():
            try:
                rec = read_record(res)
            except DataFileError:
                continue
            records.append(rec)
            by_name[rec.frame] = rec
    rows = []
    cmp_path = out / "compare_colmap.json"
    if cmp_path.exists():
        from aerial_ldp.georef.colmap_check import read_comparison

        rows = read_comparison(cmp_path)
    counts = manifest.get("counts", {})
    parts = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>aerial_ldp georef report"
             f"</title><style>{_CSS}</style></head><body>",
             "<h1>Georeferencing report</h1>",
             f"<p>Output directory <code>{html.escape(str(out.resolve()))}</code>; CRS "
             f"<code>{html.escape(str(manifest.get('crs')))}</code>; frames: "
             f"{counts.get('done', 0)} done, {counts.get('done_with_warnings', 0)} done with "
             f"warnings, {counts.get('failed', 0)} failed, {counts.get('pending', 0)} "
             "pending.</p>",
             "<p id='render-check'>rendered: (script did not run)</p>"]
    # batch table
    parts.append("<h2>Frames</h2><table><tr><th>frame</th><th>status</th><th>matches</th>"
                 "<th>consensus</th><th>rms px</th><th>E/x</th><th>N/y</th><th>h</th>"
                 "<th>heading</th><th>pitch</th><th>roll</th><th>sd X m</th><th>sd Y m</th>"
                 "<th>sd Z m</th><th>from previous m</th><th>azimuth deg</th>"
                 "<th>reason</th></tr>")
    legs = _legs([by_name.get(e["frame"]) for e in entries])
    for e, leg in zip(entries, legs, strict=True):
        r = by_name.get(e["frame"])
        cls = {"done": "", "done_with_warnings": " class='warned'"}.get(e["status"],
                                                                       " class='failed'")
        if r is not None and r.ok:
            c, hpr, sd = r.center["crs"], r.attitude["heading_pitch_roll"], r.std or {}
            weak = (f"weak pose ({len(r.consensus_ids)} members)" if r.stats.get("weak")
                    else "")
            cells = [len(r.matches), len(r.consensus_ids), r.residual_rms_px, c[0], c[1], c[2],
                     hpr[0], hpr[1], hpr[2], sd.get("X"), sd.get("Y"), sd.get("Z"), *leg,
                     "; ".join(([weak] if weak else []) + list(r.warnings))]
        else:
            cells = ["-"] * 14 + ["; ".join([e.get("reason", ""),
                                             *((r.warnings if r is not None else []))])]
        parts.append(f"<tr{cls}><td><a href='#frame-{html.escape(e['frame'])}'>"
                     f"{html.escape(e['frame'])}</a></td><td>{html.escape(e['status'])}</td>"
                     + "".join(f"<td>{_fmt(v, 2)}</td>" for v in cells) + "</tr>")
    parts.append("</table>")
    fig = _fig_footprints(out, records, max_orthos=max_figures)
    if fig:
        parts += ["<h2>Footprints</h2>", _img(fig, "footprints over the ortho")]
    fig = _fig_consensus(records)
    if fig:
        parts += ["<h2>Consensus and standard deviations</h2>", _img(fig, "consensus and std")]
    if rows:
        parts.append("<h2>Comparison with pycolmap (estimate_and_refine_absolute_pose)</h2>")
        fig = _fig_compare(rows)
        if fig:
            parts.append(_img(fig, "pycolmap comparison"))
        heads = ["frame", "matches", "LD inliers", "COLMAP inliers", "both", "Jaccard",
                 "position diff m", "rotation diff deg", "LD pos err m", "COLMAP pos err m",
                 "LD rot err deg", "COLMAP rot err deg"]
        parts.append("<table><tr>" + "".join(f"<th>{h}</th>" for h in heads) + "</tr>")
        for row in rows:
            vals = [row.frame, row.matches, row.ld_inliers, row.colmap_inliers, row.both_inliers,
                    row.jaccard, row.position_diff_m, row.rotation_diff_deg,
                    row.ld_position_error_m, row.colmap_position_error_m,
                    row.ld_rotation_error_deg, row.colmap_rotation_error_deg]
            parts.append("<tr>" + "".join(f"<td>{_fmt(v, 4)}</td>" for v in vals) + "</tr>")
        parts.append("</table>")
    parts.append("<h2>Per frame</h2>")
    figures_left = max_figures
    for e in entries:
        name = e["frame"]
        r = by_name.get(name)
        parts.append(f"<section class='frame' id='frame-{html.escape(name)}'>"
                     f"<h3>{html.escape(name)} &mdash; {html.escape(e['status'])}</h3>")
        if r is not None and r.ok:
            opk = r.attitude["omega_phi_kappa"]
            ll = r.center["lon_lat_h"]
            parts.append(f"<p>lat {ll[1]:.7f}, lon {ll[0]:.7f}, h {ll[2]:.2f} m (ellipsoidal); "
                         f"omega/phi/kappa {opk[0]:.4f} / {opk[1]:.4f} / {opk[2]:.4f} deg; "
                         f"triples considered {r.stats.get('triples_considered')}, camera "
                         f"positions considered {r.stats.get('positions_considered')}.</p>")
            for w in r.warnings:
                parts.append(f"<p class='warned'>warning: {html.escape(w)}</p>")
            if figures_left > 0:
                parts.append(_img(_fig_residuals(r), f"residuals of {name}"))
                figures_left -= 1
            else:
                parts.append(f"<p>(residual figure omitted: more than {max_figures} frames)</p>")
        else:
            reason = e.get("reason") or (r.reason if r else "not processed yet")
            parts.append(f"<p class='failed'>{html.escape(reason)}</p>")
            for w in (r.warnings if r is not None else []):
                parts.append(f"<p class='warned'>warning: {html.escape(w)}</p>")
        parts.append("</section>")
    parts += [_SCRIPT, "</body></html>"]
    path = Path(path) if path else out / REPORT_NAME
    write_text(path, "\n".join(parts))
    return path
