#!/usr/bin/env python3
"""Check DIR/report.html against DIR/REPORT.md with Python's own HTML parser: every figure of the
Markdown is embedded as a data URL decoding to the very bytes of the PNG beside it, the sections
are the Markdown's, verdicts are marked and no figure is reported missing.
Usage: check-report-html.py DIR [--md NAME]

With --md NAME (e.g. `faults.md`, a report without figures or findings), the Markdown is NAME,
figures are checked when it has any, and instead of the findings every table row of the
Markdown must be a row of the page (its first cell)."""
import base64
import html
import html.parser
import pathlib
import re
import sys


class Page(html.parser.HTMLParser):
    def __init__(self):
        super().__init__()
        self.figures, self.headings, self.verdicts = {}, [], 0
        self._figure, self._in_h2 = None, False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "figure":
            self._figure = a.get("data-file")
        elif tag == "img" and self._figure:
            self.figures[self._figure] = a.get("src", "")
        elif tag == "h2":
            self._in_h2 = True
            self.headings.append("")
        elif tag == "tr" and a.get("class") in ("agrees", "differs", "informative"):
            self.verdicts += 1

    def handle_endtag(self, tag):
        if tag == "figure":
            self._figure = None
        elif tag == "h2":
            self._in_h2 = False

    def handle_data(self, data):
        if self._in_h2:
            self.headings[-1] += data


def main(d, md_name=None):
    page_text = (d / "report.html").read_text(encoding="utf-8")
    md = (d / (md_name or "REPORT.md")).read_text(encoding="utf-8")
    page = Page()
    page.feed(page_text)
    want = re.findall(r"^!\[\]\((.+)\)$", md, re.M)
    assert want or md_name, "no figures in REPORT.md"
    for f in want:
        src = page.figures.get(f)
        assert src, f"{f}: not in report.html"
        assert src.startswith("data:image/png;base64,"), f"{f}: not a base64 PNG"
        assert base64.b64decode(src.split(",", 1)[1]) == (d / f).read_bytes(), f"{f}: bytes differ"
    assert len(page.figures) == len(set(want)), (sorted(page.figures), want)
    titles = re.findall(r"^## (.+)$", md, re.M)
    assert page.headings == titles, (page.headings, titles)
    if md_name:
        cells = re.findall(r"^\| ([^|]+?) \|", md, re.M)
        rows = [c for c in cells if not c.startswith("---")]
        assert rows, f"no table in {md_name}"
        missing = [c for c in rows if f"<td>{html.escape(c, quote=False)}</td>" not in page_text
                   and f"<th>{html.escape(c, quote=False)}</th>" not in page_text]
        assert not missing, f"table rows not on the page: {missing[:5]}"
        rows = len(rows)
    else:
        table = md.split("\n## ")[1].splitlines()  # the findings section: heading, blank, table
        rows = sum(1 for line in table[3:] if line.startswith("| "))
        assert page.verdicts == rows and rows > 0, (page.verdicts, rows)
    assert 'class="missing"' not in page_text, "a figure is marked missing"
    assert "http://" not in page_text and "https://" not in page_text, "external reference"
    print(f"report.html: {len(want)} figures embedded, {len(titles)} sections, {rows} "
          + ("table rows" if md_name else "verdicts"))


if __name__ == "__main__":
    main(pathlib.Path(sys.argv[1]), sys.argv[sys.argv.index("--md") + 1] if "--md" in sys.argv else None)
