"""The self-contained reproduction page: claims, figures, tables; images embedded as data URIs.

The page loads nothing from anywhere (no scripts, styles or images by URL). A small inline
script sets ``document.body.dataset.imagesLoaded`` to ``"yes"`` once every ``img`` is
complete with a non-zero natural width (``"no"`` if one failed), which the headless-browser
test reads from the dumped DOM.
"""

from __future__ import annotations

import html
import math

from .claims import PARTLY, REPRODUCED, Assessment
from .figures import data_uri

_STYLE = """
body { font-family: sans-serif; max-width: 1100px; margin: 1em auto; padding: 0 1em; color: #222; }
table { border-collapse: collapse; margin: 0.5em 0 1.5em; font-size: 0.85em; }
th, td { border: 1px solid #bbb; padding: 3px 6px; vertical-align: top; text-align: left; }
th { background: #eee; }
.reproduced { background: #d9f2d9; } .partly { background: #fff2cc; } .not { background: #f8d7d7; }
blockquote { margin: 0.3em 1em; font-style: italic; color: #444; }
.fig { display: inline-block; margin: 0.3em; vertical-align: top; }
.small { font-size: 0.85em; color: #555; }
"""

_SCRIPT = """
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var ok = imgs.every(function (i) { return i.complete && i.naturalWidth > 0; });
  document.body.dataset.imagesLoaded = ok ? 'yes' : 'no';
  document.body.dataset.imageCount = String(imgs.length);
});
"""


def _cls(verdict: str) -> str:
    return "reproduced" if verdict == REPRODUCED else ("partly" if verdict == PARTLY else "not")


def _e(text) -> str:
    return html.escape(str(text))


def _k(k) -> str:
    if k is None or any(isinstance(x, float) and math.isnan(x) for x in k):
        return "n/a"
    return f"[{k[0]:.2f} {k[1]:.2f}]"


def render(
    assessments: list[Assessment],
    figures: list[dict],
    table61: list[dict],
    catch: dict,
    compute: list[dict],
    stability: list[dict],
    meta: dict,
) -> str:
    """The page's HTML.

    Parameters
    ----------
    assessments : list of Assessment
        The claims, evaluated.
    figures : list of dict
        ``number, caption, scenario, images: [(label, png bytes, status)]``.
    table61 : list of dict
        Rows of :func:`pendubot.studies.claims.table_6_1`.
    catch : dict
        ``{variant: {family: {tuning: v_max or None}}}``.
    compute : list of dict
        Rows of the benchmark (``name, calls, p50_us, p99_us``).
    stability : list of dict
        Rows of :func:`pendubot.studies.stability.stability_table`.
    meta : dict
        ``title, started, wall_s, quick, mode, runs, duration, counts, borderline`` (claim ids),
        ``starts, other_starts`` (ensemble sizes).
    """
    out = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>{_e(meta['title'])}</title><style>{_STYLE}</style></head><body>",
        f"<h1>{_e(meta['title'])}</h1>",
        f"<p class='small'>Generated {_e(meta['started'])} by <code>pendubot reproduce{' --quick' if meta['quick'] else ''}"
        f"</code> in {meta['wall_s']:.0f} s: {meta['runs']} co-simulation runs ({_e(meta['mode'])}), "
        f"{meta['duration']:g} s per figure run. Verdicts: {_e(meta['counts'])}"
        + (f" (borderline: {_e(', '.join(meta['borderline']))})" if meta["borderline"] else "")
        + f". A claim about an amplitude, an RMS, an excursion or whether a run keeps the arm is judged on the "
        f"medians over {meta['starts']} perturbed starts ({meta['other_starts']} under the other assumptions); its "
        f"values read median [min, max] over the starts. The report's figures exist only as "
        f"captions in its text, so each is shown by its caption beside this project's run of the same controller.</p>",
        "<h2>Claims</h2><table><tr><th>id</th><th>section</th><th>claim (quoted)</th><th>report</th>"
        "<th>this project</th><th>verdict</th></tr>",
    ]
    for a in assessments:
        c = a.claim
        out.append(
            f"<tr class='{_cls(a.base.verdict)}'><td><a href='#{_e(c.id)}'>{_e(c.id)}</a></td>"
            f"<td>{_e(c.section)}</td><td>{_e(c.quote)}</td><td>{_e(c.report_value)}</td>"
            f"<td>{_e(a.base.value)}</td><td>{_e(a.base.verdict_text)}</td></tr>"
        )
    out.append("</table>")
    fig_of = {f["scenario"]: f["number"] for f in figures}
    for a in assessments:
        c = a.claim
        out.append(
            f"<h3 id='{_e(c.id)}'>{_e(c.id)} (section {_e(c.section)}): {_e(a.base.verdict_text)}</h3>"
            f"<blockquote>&ldquo;{_e(c.quote)}&rdquo;</blockquote>"
            f"<p><b>Metric.</b> {_e(c.metric)}</p><p><b>Report.</b> {_e(c.report_value)} &nbsp; "
            f"<b>Project.</b> {_e(a.base.value)}</p><p><b>Reason.</b> {_e(a.reason)}</p>"
        )
        numbers = [fig_of[s] for s in c.scenarios if s in fig_of]
        if numbers:
            out.append(
                "<p class='small'>Plots: " + ", ".join(f"<a href='#fig-{_e(n)}'>Fig. {_e(n)}</a>" for n in dict.fromkeys(numbers)) + "</p>"
            )
        if a.flips:
            out.append("<table><tr><th>assumption</th><th>verdict</th><th>value</th></tr>")
            out.extend(
                f"<tr class='{_cls(e.verdict)}'><td>{_e(v)}</td><td>{_e(e.verdict_text)}</td><td>{_e(e.value)}</td></tr>"
                for v, e in a.flips
            )
            out.append("</table>")
    out.append("<h2>Figures</h2>")
    for f in figures:
        out.append(
            f"<h3 id='fig-{_e(f['number'])}'>Fig. {_e(f['number'])}</h3><blockquote>&ldquo;{_e(f['caption'])}&rdquo;</blockquote>"
            f"<p class='small'>scenario <code>cosim/scenarios/{_e(f['scenario'])}.toml</code></p>"
        )
        for label, png, status in f["images"]:
            out.append(
                f"<div class='fig'><img src='{data_uri(png)}' alt='{_e(label)}' width='460'>"
                f"<div class='small'>{_e(label)}: {_e(status)}</div></div>"
            )
    out.append(
        "<h2>Table 6.1 recomputed (eq. 6.2, first 25 s, filtered states)</h2><table><tr><th>h_sub [s]</th>"
        "<th>controller</th><th>family</th><th>report K-hat</th><th>project K-hat</th><th>rel. error</th>"
        "<th>MPC-2 with the gradient of J</th><th>designed gains (dlqr)</th><th>relative residual</th>"
        "<th>run</th></tr>"
    )
    for r in table61:
        ok = r["rel_error"] <= 0.25
        out.append(
            f"<tr class='{'reproduced' if ok else ('partly' if r['rel_error'] <= 0.5 else 'not')}'>"
            f"<td>{r['h_sub']:g}</td><td>{r['controller']}</td><td>{_e(r['family'])}</td><td>{_k(r['report'])}</td>"
            f"<td>{_k(r['project'])}</td><td>{100 * r['rel_error']:.0f} %</td>"
            f"<td>{_k(r.get('project_full_gradient'))}</td><td>{_k(r['design'])}</td>"
            f"<td>{r['relative_residual']:.2f}</td><td>{'balanced' if r['balanced'] else 'lost control'}</td></tr>"
        )
    out.append("</table>")
    out.append(
        "<h2>Catch velocity (6.7)</h2><p class='small'>Largest pendulum velocity (rad/s) caught from the entry "
        "of event 6's zone: phi0 = -(pi/4 - 0.01), arm upright at rest; caught = |psi| &lt; pi/2 throughout and "
        "settled (|phi| &lt; 0.2, |psi| &lt; 0.5) over the last 2 s of 6 s. Report: best LQR 4.9, NLC 6.2.</p>"
        "<table><tr><th>configuration</th><th>family</th><th>tuning</th><th>v_max [rad/s]</th></tr>"
    )
    for variant, fams in catch.items():
        for family, members in fams.items():
            for label, v in members.items():
                out.append(
                    f"<tr><td>{_e(variant)}</td><td>{_e(family)}</td><td>{_e(label)}</td>"
                    f"<td>{'none' if v is None else f'{v:.2f}'}</td></tr>"
                )
    out.append("</table>")
    out.append(
        "<h2>Compute time per control signal (6.7)</h2><table><tr><th>controller (benchmarks/mpc_solve.py)</th>"
        "<th>calls</th><th>p50 [us]</th><th>p99 [us]</th><th>report [us]</th></tr>"
    )
    report_us = {
        "NLC (5 ms)": "150",
        "MPC-1 (5 ms, T = 5 ms, 20 it)": "500",
        "MPC-2 as in the report (25 ms, gradient = report)": "up to 30 000",
    }
    for r in compute:
        out.append(
            f"<tr><td>{_e(r['name'])}</td><td>{r['calls']}</td><td>{r['p50_us']:.1f}</td><td>{r['p99_us']:.1f}</td>"
            f"<td>{_e(report_us.get(r['name'], ''))}</td></tr>"
        )
    out.append("</table>")
    out.append(
        "<h2>Eq. 5.3 with and without J2 phid: linearised cascade</h2><table><tr><th>eps [s]</th>"
        "<th>controller</th><th>max Re, with J2 phid [1/s]</th><th>max Re, without [1/s]</th></tr>"
    )
    for r in stability:
        out.append(
            f"<tr class='{'not' if r['max_re_drop'] > 0 else 'reproduced'}'><td>{r['eps']:g}</td>"
            f"<td>{r['candidate']}</td><td>{r['max_re_full']:.3f}</td><td>{r['max_re_drop']:.3f}</td></tr>"
        )
    out.append(f"</table><script>{_SCRIPT}</script></body></html>")
    return "\n".join(out)
