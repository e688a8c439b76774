"""report.html: one self-contained page (figures embedded as base64, no external links)."""
from __future__ import annotations

import base64
import html
import math

import pandas as pd

from .. import __version__

CSS = """
body{font-family:system-ui,-apple-system,Segoe UI,Helvetica,Arial,sans-serif;margin:2em auto;
max-width:1250px;color:#222;line-height:1.4;padding:0 1em}
h1{font-size:1.6em}h2{font-size:1.25em;border-bottom:1px solid #ccc;padding-bottom:.2em;
margin-top:2em}table{border-collapse:collapse;font-size:.85em;margin:.6em 0}
td,th{border:1px solid #ccc;padding:.25em .5em;text-align:left;vertical-align:top}
th{background:#f2f2f2}td.num{text-align:right;font-variant-numeric:tabular-nums}
.yes{color:#1a7f37;font-weight:600}.no{color:#b42318;font-weight:600}.bound{color:#8a6d00}
figure{margin:1em 0}figure img{max-width:100%;border:1px solid #ddd}
figcaption{font-size:.85em;color:#555}.thumbs{display:flex;flex-wrap:wrap;gap:8px}
.thumbs figure{width:300px;margin:0}.thumbs img{width:300px}
.chrono{display:flex;flex-wrap:wrap;gap:10px}.chrono figure{width:600px;margin:0}
.chrono img{width:600px}
.note{font-size:.85em;color:#555}code{background:#f5f5f5;padding:0 .2em}
"""


def esc(x) -> str:
    return html.escape(str(x), quote=True)


def fmt(v, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float)):
        return f"{v:.{digits}g}"
    return str(v)


def img(png: bytes, alt: str, mime: str = "image/png") -> str:
    data = base64.b64encode(png).decode("ascii")
    return f'<img alt="{esc(alt)}" src="data:{mime};base64,{data}">'


def verdict(ok) -> str:
    if ok is None:
        return '<span class="bound" title="no interval, or nothing measured">n/a</span>'
    return '<span class="yes">yes</span>' if ok else '<span class="no">no</span>'


def table(df: pd.DataFrame, columns=None, num=(), digits: int = 4, verdicts=()) -> str:
    columns = list(columns or df.columns)
    out = ["<table><tr>" + "".join(f"<th>{esc(c)}</th>" for c in columns) + "</tr>"]
    for _, r in df.iterrows():
        cells = []
        for c in columns:
            v = r.get(c)
            if c in verdicts:
                unknown = v is None or (isinstance(v, float) and math.isnan(v))
                cells.append(f"<td>{verdict(None if unknown else bool(v))}</td>")
            elif c in num:
                cells.append(f'<td class="num">{esc(fmt(v, digits))}</td>')
            else:
                cells.append(f"<td>{esc(fmt(v, digits))}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


def page(title: str, sections: list[tuple[str, str]], command: str | None) -> str:
    head = (f"<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
            f"<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">"
            f"<title>{esc(title)}</title><style>{CSS}</style></head><body>")
    top = [f"<h1>{esc(title)}</h1>",
           f"<p class=\"note\">foldvision {esc(__version__)}"
           + (f"; made by <code>{esc(command)}</code>" if command else "") + "</p>",
           "<p>" + " · ".join(f'<a href="#{esc(sid)}">{esc(t)}</a>'
                              for sid, t in ((_sid(t), t) for t, _ in sections)) + "</p>"]
    body = [f'<h2 id="{esc(_sid(t))}">{esc(t)}</h2>\n{content}' for t, content in sections]
    return head + "\n".join(top + body) + "\n</body></html>\n"


def _sid(title: str) -> str:
    return "".join(ch if ch.isalnum() else "-" for ch in title.lower()).strip("-")
