"""Self-contained HTML pages: figures embedded as base64 PNG, tables from pandas.

A page is a title plus a list of sections; a section is a heading and a list of HTML
fragments made with :func:`figure`, :func:`table`, :func:`image_file` or :func:`paragraph`.
Nothing is loaded from outside the file, so a report opens anywhere.
"""

from __future__ import annotations

import base64
import html
import io
from pathlib import Path

__all__ = ["figure", "image_file", "table", "paragraph", "page", "escape"]

_STYLE = """
body{font-family:system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:2em auto;
max-width:1200px;color:#222;line-height:1.45;padding:0 1em}
h1{border-bottom:2px solid #446;padding-bottom:.2em}h2{color:#335;margin-top:1.6em}
table{border-collapse:collapse;font-size:.85em;margin:.6em 0}
th,td{border:1px solid #ccc;padding:.25em .5em;text-align:right}
th{background:#eef}td a{white-space:nowrap}td:first-child,th:first-child{text-align:left}
.flag{background:#fdd;color:#900;font-weight:bold}.ok{color:#070}
figure{display:inline-block;margin:.5em;vertical-align:top}
figcaption{font-size:.85em;color:#555;max-width:900px}
img{max-width:100%}img.thumb{max-width:none}.toc{font-size:.9em;margin:.5em 0 1em}
.note{background:#ffd;border-left:4px solid #cc0;padding:.4em .8em}
"""


def escape(text) -> str:
    """HTML-escape any value's string form."""
    return html.escape(str(text))


def figure(fig, caption: str = "", *, dpi: int = 90) -> str:
    """Embed a matplotlib figure as a base64 PNG (``<figure>`` with a caption) and close it.

    The canvas is saved as it is (no ``bbox_inches="tight"``, which draws the figure twice):
    figures lay themselves out inside it (the functions of :mod:`sgdstat.report.figures`).
    """
    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return _img(buf.getvalue(), caption)


def image_file(path, caption: str = "") -> str:
    """Embed a PNG file (read now; the page does not refer to it)."""
    return _img(Path(path).read_bytes(), caption)


def _img(png: bytes, caption: str) -> str:
    data = base64.b64encode(png).decode("ascii")
    cap = f"<figcaption>{escape(caption)}</figcaption>" if caption else ""
    return f'<figure><img src="data:image/png;base64,{data}" alt="{escape(caption)}">{cap}</figure>'


def table(df, *, float_format: str = "{:.4g}", flag_column: str | None = None,
          raw_columns=()) -> str:
    """An HTML table of a DataFrame (no index).

    Parameters
    ----------
    df : pandas.DataFrame
    float_format : str
        Format of float cells; NaN shows as an empty cell.
    flag_column : str, optional
        Rows where this column is falsy get class ``flag`` (shown red).
    raw_columns : iterable of str
        Columns holding HTML fragments (e.g. links), inserted unescaped.
    """
    cols = list(df.columns)
    raw = set(raw_columns)
    head = "".join(f"<th>{escape(c)}</th>" for c in cols)
    rows = []
    for _, row in df.iterrows():
        cls = ""
        if flag_column is not None and not bool(row[flag_column]):
            cls = ' class="flag"'
        cells = "".join(
            f"<td>{row[c] if c in raw else escape(_fmt(row[c], float_format))}</td>"
            for c in cols
        )
        rows.append(f"<tr{cls}>{cells}</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(rows)}</tbody></table>"


def _fmt(value, float_format):
    if isinstance(value, float):
        return "" if value != value else float_format.format(value)
    return value


def paragraph(text: str, *, cls: str | None = None) -> str:
    """A paragraph of escaped text."""
    attr = f' class="{cls}"' if cls else ""
    return f"<p{attr}>{escape(text)}</p>"


def _anchor(heading: str) -> str:
    return "".join(ch if ch.isalnum() else "-" for ch in heading.lower()).strip("-")


def page(title: str, sections, *, intro: str = "", toc: bool = True) -> str:
    """A complete HTML document.

    Parameters
    ----------
    title : str
    sections : list of (heading, list of str)
        HTML fragments per section; each heading gets an anchor.
    intro : str
        Raw HTML placed under the title.
    toc : bool
        Put a list of links to the sections under the intro.
    """
    body = [f"<h1>{escape(title)}</h1>", intro]
    if toc and sections:
        links = " · ".join(f'<a href="#{_anchor(h)}">{escape(h)}</a>' for h, _ in sections)
        body.append(f'<nav class="toc">{links}</nav>')
    for heading, parts in sections:
        body.append(f'<h2 id="{_anchor(heading)}">{escape(heading)}</h2>')
        body.extend(parts)
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        f"<title>{escape(title)}</title><style>{_STYLE}</style></head><body>"
        + "\n".join(body)
        + "</body></html>"
    )
