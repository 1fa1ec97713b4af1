"""One document model for the reports, rendered twice: Markdown and a self-contained HTML page (Jinja2).

A section is ``(title, level, blocks)``; a block is one of

- ``("p", text)``: a paragraph; text may use ``**bold**`` and ```code```;
- ``("summary", [text, ...])``: the highlighted list a report opens with;
- ``("ul", [text, ...])``: a list;
- ``("table", DataFrame)``: a table (NaN shows as "n/a");
- ``("img", name, png_path)`` or ``("img", name, png_path, caption)``: a figure, embedded in the HTML;
- ``("pre", text)``: preformatted text.
"""

from __future__ import annotations

import base64
import html
import math
from importlib import resources
from pathlib import Path

import pandas as pd

from sprayer_cosim.analysis.files import atomic_write_text

Block = tuple
Section = tuple[str, int, list[Block]]


class ReportError(ValueError):
    """The directory holds no results to report on, or the report cannot be written there."""


def cell(v) -> str:
    """A table cell as text: floats to 4 significant digits, NaN as n/a."""
    if isinstance(v, float):
        return "n/a" if math.isnan(v) else f"{v:.4g}"
    return str(v)


def to_markdown(df: pd.DataFrame, columns: list[str] | None = None) -> str:
    """A GitHub-flavoured Markdown table."""
    columns = columns or list(df.columns)
    lines = ["| " + " | ".join(columns) + " |", "|" + "|".join(" --- " for _ in columns) + "|"]
    for _, row in df[columns].iterrows():
        lines.append("| " + " | ".join(cell(row[c]) for c in columns) + " |")
    return "\n".join(lines)


def inline_html(text: str) -> str:
    """The little Markdown the reports' prose uses, **bold** and `code`, as escaped HTML."""
    parts = html.escape(text).split("**")
    text = "".join(f"<strong>{p}</strong>" if i % 2 else p for i, p in enumerate(parts))
    parts = text.split("`")
    return "".join(f"<code>{p}</code>" if i % 2 else p for i, p in enumerate(parts))


def render_markdown(title: str, sections: list[Section], directory: Path) -> str:
    md = [f"# {title}", ""]
    for heading, level, blocks in sections:
        md += ["#" * level + f" {heading}", ""]
        for kind, *body in blocks:
            if kind == "p":
                md += [body[0], ""]
            elif kind in ("ul", "summary"):
                md += [f"- {item}" for item in body[0]] + [""]
            elif kind == "table":
                md += [to_markdown(body[0]), ""]
            elif kind == "img":
                md += [f"![{body[0]}]({Path(body[1]).relative_to(directory).as_posix()})", ""]
                if len(body) > 2 and body[2]:
                    md += [f"*{body[2]}*", ""]
            elif kind == "pre":
                md += ["```", body[0], "```", ""]
    return "\n".join(md) + "\n"


def _html_block(kind: str, body: list) -> dict:
    from markupsafe import Markup

    if kind == "p":
        return {"kind": "p", "html": Markup(inline_html(body[0]))}
    if kind in ("ul", "summary"):
        return {"kind": kind, "entries": [Markup(inline_html(item)) for item in body[0]]}
    if kind == "table":
        df = body[0]
        return {
            "kind": "table",
            "columns": list(df.columns),
            "rows": [[cell(v) for v in r] for r in df.itertuples(index=False)],
        }
    if kind == "img":
        data = base64.b64encode(Path(body[1]).read_bytes()).decode()
        caption = Markup(inline_html(body[2])) if len(body) > 2 and body[2] else ""
        return {"kind": "img", "alt": body[0], "data": data, "caption": caption}
    if kind == "pre":
        return {"kind": "pre", "text": body[0]}
    raise ValueError(f"unknown block kind {kind!r}")


def render_html(title: str, sections: list[Section]) -> str:
    import jinja2

    env = jinja2.Environment(autoescape=True, trim_blocks=True, lstrip_blocks=True, undefined=jinja2.StrictUndefined)
    template = env.from_string(
        resources.files("sprayer_cosim.analysis").joinpath("templates/report.html.j2").read_text()
    )
    model = [
        {"title": heading, "level": level, "id": "", "blocks": [_html_block(kind, body) for kind, *body in blocks]}
        for heading, level, blocks in sections
    ]
    return template.render(title=title, sections=model)


def write_document(directory: Path, stem: str, title: str, sections: list[Section]) -> dict[str, Path]:
    """``directory/<stem>.md`` and a self-contained ``directory/<stem>.html`` from one section list."""
    paths = {"md": directory / f"{stem}.md", "html": directory / f"{stem}.html"}
    atomic_write_text(paths["md"], render_markdown(title, sections, directory))
    atomic_write_text(paths["html"], render_html(title, sections))
    return paths


def write_table(folder: Path, key: str, df: pd.DataFrame, title: str, columns: list[str] | None = None) -> None:
    """``folder/<key>.csv`` and ``folder/<key>.md`` (with its title), both atomically."""
    atomic_write_text(folder / f"{key}.csv", df.to_csv(index=False))
    atomic_write_text(folder / f"{key}.md", f"## {title}\n\n" + to_markdown(df, columns) + "\n")
