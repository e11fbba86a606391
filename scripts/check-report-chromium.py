#!/usr/bin/env python3
"""Render DIR/report.html in headless Chromium and check that every figure of DIR/REPORT.md is
on the page as a decoded image; write a screenshot.

  check-report-chromium.py DIR [--screenshot FILE.png] [--md NAME]

With --md NAME (a report without figures, e.g. `faults.md`) the figures of NAME are checked
when there are any, and the page must render a table row for every table row of NAME.

A copy of the page with a small script appended is loaded with `--dump-dom`: on `load` the
script lists every <figure> with its <img>'s decode state (complete, natural size) into a <pre>,
which the dumped DOM carries back. The page itself is untouched. A second run takes the
screenshot (`--screenshot`). The last line is `N passed, M failed`.
"""
import argparse
import json
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile

PROBE = """<script>
window.addEventListener('load', () => {
  const figs = [...document.querySelectorAll('figure')].map(f => {
    const img = f.querySelector('img');
    return {file: f.dataset.file || '', ok: !!img && img.complete && img.naturalWidth > 0,
            width: img ? img.naturalWidth : 0, height: img ? img.naturalHeight : 0};
  });
  const pre = document.createElement('pre');
  pre.id = 'render-check';
  pre.textContent = JSON.stringify({figs, rows: document.querySelectorAll('tr').length});
  document.body.appendChild(pre);
});
</script>"""


def chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    sys.exit("check-report-chromium: no chromium (apt-get install chromium)")


def run(args, timeout=120):
    base = [chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
            "--virtual-time-budget=10000"]
    return subprocess.run(base + args, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          text=True, timeout=timeout)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--screenshot")
    ap.add_argument("--md")
    a = ap.parse_args()
    d = pathlib.Path(a.dir)
    md = (d / (a.md or "REPORT.md")).read_text()
    wanted = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", md)
    md_rows = sum(1 for line in md.splitlines() if line.startswith("| "))  # heading + body rows
    page = (d / "report.html").read_text()
    passed = failed = 0

    def check(ok, what):
        nonlocal passed, failed
        if ok:
            passed += 1
        else:
            failed += 1
            print("FAIL:", what)

    with tempfile.TemporaryDirectory() as tmp:
        probe = pathlib.Path(tmp) / "probe.html"
        probe.write_text(page.replace("</body>", PROBE + "</body>") if "</body>" in page else page + PROBE)
        res = run(["--dump-dom", probe.as_uri()])
        m = re.search(r'<pre id="render-check">(.*?)</pre>', res.stdout, re.S)
        check(m is not None, f"chromium rendered no probe result (exit {res.returncode}): {res.stderr[-300:]}")
        probe = json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&")) if m else {}
        figs = probe.get("figs", [])
        rendered = {f["file"]: f for f in figs}
        if a.md:
            check(probe.get("rows", 0) >= md_rows > 0,
                  f"{probe.get('rows')} table rows rendered, {md_rows} in {a.md}")
        else:
            check(len(wanted) > 0, "REPORT.md references no figure")
        for w in wanted:
            f = rendered.get(w)
            check(f is not None, f"{w}: not on the rendered page")
            if f:
                check(f["ok"], f"{w}: image not decoded by chromium ({f})")
        print(f"chromium: {len(figs)} figures rendered: " +
              ", ".join(f"{f['file']} {f['width']}x{f['height']}" for f in figs))
    if a.screenshot:
        shot = pathlib.Path(a.screenshot).resolve()
        res = run([f"--screenshot={shot}", "--window-size=1280,2400", (d / "report.html").resolve().as_uri()])
        ok = shot.exists() and shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        check(ok, f"no screenshot written (exit {res.returncode}): {res.stderr[-300:]}")
        if ok:
            print(f"screenshot: {shot} ({shot.stat().st_size} bytes)")
    print(f"{passed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
