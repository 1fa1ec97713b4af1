"""analysis/document.py: one section list rendered as Markdown and as a self-contained page, block by block.

The page is parsed back with the standard library's HTML parser (not by our own string matching), and the
Markdown is compared line by line with what each block must give.
"""

import base64
import math
from html.parser import HTMLParser

import pandas as pd
import pytest

from sprayer_cosim.analysis.document import (
    cell,
    inline_html,
    render_html,
    render_markdown,
    to_markdown,
    write_document,
    write_table,
)

PNG = base64.b64decode(
    "iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mP8/5+hHgAHggJ/PchI7wAAAABJRU5ErkJggg=="
)


class Page(HTMLParser):
    """The page's elements in order: (tag, attributes, text directly inside)."""

    def __init__(self):
        super().__init__()
        self.elements, self.stack = [], []

    def handle_starttag(self, tag, attrs):
        self.elements.append([tag, dict(attrs), ""])
        self.stack.append(self.elements[-1])

    def handle_endtag(self, tag):
        while self.stack and self.stack.pop()[0] != tag:
            pass

    def handle_data(self, data):
        if self.stack:
            self.stack[-1][2] += data


def parse(text: str) -> list:
    p = Page()
    p.feed(text)
    return p.elements


def test_cells_and_markdown_tables():
    assert cell(math.nan) == "n/a" and cell(1.234567) == "1.235" and cell(12345.0) == "1.234e+04"
    assert cell(3) == "3" and cell("x") == "x" and cell(None) == "None"
    df = pd.DataFrame({"a": [1.0, math.nan], "b": ["x", "y"], "c": [3, 4]})
    assert to_markdown(df) == "| a | b | c |\n| --- | --- | --- |\n| 1 | x | 3 |\n| n/a | y | 4 |"
    assert to_markdown(df, ["c", "a"]) == "| c | a |\n| --- | --- |\n| 3 | 1 |\n| 4 | n/a |"


def test_inline_markup_is_escaped_then_marked():
    assert inline_html("a **b** `c<d>` & e") == "a <strong>b</strong> <code>c&lt;d&gt;</code> &amp; e"
    assert inline_html("**one** and **two**") == "<strong>one</strong> and <strong>two</strong>"
    assert inline_html("no markup") == "no markup"


@pytest.fixture
def sections(tmp_path):
    (tmp_path / "figures").mkdir()
    png = tmp_path / "figures" / "run.png"
    png.write_bytes(PNG)
    df = pd.DataFrame({"metric": ["IAE"], "value": [0.5]})
    return [
        ("Summary", 2, [("summary", ["first **bold**", "second"])]),
        ("Text", 2, [("p", "a `code` <tag>"), ("ul", ["one", "two"]), ("pre", "x < y\n  indented")]),
        ("Table", 3, [("table", df)]),
        ("Figures", 3, [("img", "run a", png, "its **caption**"), ("img", "run b", png)]),
    ]


def test_the_markdown_of_every_block(tmp_path, sections):
    md = render_markdown("Title", sections, tmp_path)
    assert md == "\n".join(
        [
            "# Title", "",
            "## Summary", "", "- first **bold**", "- second", "",
            "## Text", "", "a `code` <tag>", "", "- one", "- two", "", "```", "x < y\n  indented", "```", "",
            "### Table", "", "| metric | value |\n| --- | --- |\n| IAE | 0.5 |", "",
            "### Figures", "", "![run a](figures/run.png)", "", "*its **caption***", "",
            "![run b](figures/run.png)", "",
        ]
    ) + "\n"  # fmt: skip


def test_the_page_of_every_block(sections):
    page = render_html("Title <1>", sections)
    assert page.startswith("<!DOCTYPE html>")
    els = parse(page)
    tags = [e[0] for e in els]
    assert next(e for e in els if e[0] == "title")[2] == "Title <1>"  # escaped in the source, the text back
    assert "&lt;1&gt;" in page
    headings = [(e[0], e[2]) for e in els if e[0] in ("h1", "h2", "h3")]
    assert headings == [("h1", "Title <1>"), ("h2", "Summary"), ("h2", "Text"), ("h3", "Table"), ("h3", "Figures")]
    assert all(e[1] == {} for e in els if e[0] in ("h2", "h3"))  # no anchors: the sections have no ids
    summary = next(e for e in els if e[0] == "div")
    assert summary[1] == {"class": "summary"}
    items = [e[2] for e in els if e[0] == "li"]
    assert items == ["first ", "second", "one", "two"]  # "bold" sits in its own <strong>
    assert [e[2] for e in els if e[0] == "strong"] == ["bold", "caption"]
    assert [e[2] for e in els if e[0] == "code"] == ["code"]
    assert next(e for e in els if e[0] == "p")[2] == "a  <tag>"
    assert next(e for e in els if e[0] == "pre")[2] == "x < y\n  indented"
    assert [e[2] for e in els if e[0] == "th"] == ["metric", "value"]
    assert [e[2] for e in els if e[0] == "td"] == ["IAE", "0.5"]
    imgs = [e[1] for e in els if e[0] == "img"]
    assert [i["alt"] for i in imgs] == [i["title"] for i in imgs] == [i["data-run"] for i in imgs] == ["run a", "run b"]
    assert all(base64.b64decode(i["src"].removeprefix("data:image/png;base64,")) == PNG for i in imgs)
    assert tags.count("figcaption") == 1 and tags.count("figure") == 2
    assert [e[2] for e in els if e[0] == "figcaption"] == ["its "]


def test_an_unknown_block_is_refused_by_kind():
    with pytest.raises(ValueError, match="^unknown block kind 'video'$"):
        render_html("T", [("S", 2, [("video", "x")])])


def test_the_document_and_the_table_files(tmp_path, sections):
    paths = write_document(tmp_path, "report", "Title", sections)
    assert paths == {"md": tmp_path / "report.md", "html": tmp_path / "report.html"}
    assert paths["md"].read_text() == render_markdown("Title", sections, tmp_path)
    assert paths["html"].read_text() == render_html("Title", sections)
    df = pd.DataFrame({"a": [1.5, math.nan], "b": ["x", "y"]})
    write_table(tmp_path, "t", df, "A title", ["b"])
    assert (tmp_path / "t.csv").read_text() == "a,b\n1.5,x\n,y\n"
    assert (tmp_path / "t.md").read_text() == "## A title\n\n| b |\n| --- |\n| x |\n| y |\n"
    write_table(tmp_path, "u", df, "All")
    assert (tmp_path / "u.md").read_text().splitlines()[2] == "| a | b |"
