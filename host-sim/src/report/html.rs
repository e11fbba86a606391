//! [`Report`] → one self-contained HTML page: inline CSS, figures embedded as base64 PNG
//! (`data:` URLs), verdicts coloured, a contents list. It needs no network and no other file.

use std::fmt::Write as _;
use std::path::Path;

use base64::Engine as _;

use super::{Block, Figure, Findings, Report, Table, Verdict};

const STYLE: &str = "body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;\
line-height:1.45;color:#222}h1{font-size:1.6em}h2{margin-top:2em;border-bottom:1px solid #ccc}\
table{border-collapse:collapse;margin:1em 0;font-size:.9em}th,td{border:1px solid #bbb;padding:.3em .5em;\
vertical-align:top;text-align:left}th{background:#f0f0f0}figure{margin:1em 0}img{max-width:100%;height:auto}\
figcaption{font-size:.85em;color:#555}.agrees{background:#d8f5d8}.differs{background:#fadada}\
.informative{background:#f4f4f4}.missing{color:#a00;font-weight:bold}nav ul{columns:2}code{background:#f4f4f4}";

/// The report as one HTML document; figures are read from `dir` (a missing or unreadable one is
/// marked in place, it does not fail the page).
pub fn render(report: &Report, dir: &Path) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{}</title>\n\
         <style>{STYLE}</style>\n</head>\n<body>\n<h1>{}</h1>\n",
        escape(&report.title),
        inline(&report.title)
    );
    contents(&mut h, report);
    blocks(&mut h, &report.preamble, dir);
    if let Some(f) = &report.findings {
        findings(&mut h, f);
    }
    for (i, s) in report.sections.iter().enumerate() {
        let _ = writeln!(h, "<section id=\"s{i}\">\n<h2>{}</h2>", inline(&s.title));
        blocks(&mut h, &s.blocks, dir);
        h.push_str("</section>\n");
    }
    if let Some(footer) = &report.footer {
        let _ = writeln!(h, "<hr>\n<p>{}</p>", inline(footer));
    }
    h.push_str("</body>\n</html>\n");
    h
}

fn contents(h: &mut String, report: &Report) {
    h.push_str("<nav><ul>\n");
    if let Some(f) = &report.findings {
        let _ = writeln!(h, "<li><a href=\"#findings\">{}</a></li>", inline(&f.title));
    }
    for (i, s) in report.sections.iter().enumerate() {
        let _ = writeln!(h, "<li><a href=\"#s{i}\">{}</a></li>", inline(&s.title));
    }
    h.push_str("</ul></nav>\n");
}

fn findings(h: &mut String, f: &Findings) {
    let count = |v: Verdict| f.rows.iter().filter(|r| r.verdict == v).count();
    let _ = writeln!(
        h,
        "<section id=\"findings\">\n<h2>{}</h2>\n<p>{} agree, {} differ, {} for information.</p>",
        inline(&f.title),
        count(Verdict::Agrees),
        count(Verdict::Differs),
        count(Verdict::Informative)
    );
    h.push_str(
        "<table>\n<tr><th>figure</th><th>paper's claim</th><th>this run</th><th>verdict</th></tr>\n",
    );
    for r in &f.rows {
        let (class, word) = match r.verdict {
            Verdict::Agrees => ("agrees", "agrees"),
            Verdict::Differs => ("differs", "differs"),
            Verdict::Informative => ("informative", "—"),
        };
        let _ = writeln!(
            h,
            "<tr class=\"{class}\"><td>{}</td><td>{}</td><td>{}</td><td><strong>{word}</strong></td></tr>",
            inline(&r.figure),
            inline(&r.claim),
            inline(&r.observed)
        );
    }
    h.push_str("</table>\n</section>\n");
}

fn blocks(h: &mut String, blocks: &[Block], dir: &Path) {
    for b in blocks {
        match b {
            Block::Paragraph(p) => {
                let _ = writeln!(h, "<p>{}</p>", inline(p));
            }
            Block::Bullets(items) => {
                h.push_str("<ul>\n");
                for i in items {
                    let _ = writeln!(h, "<li>{}</li>", inline(i));
                }
                h.push_str("</ul>\n");
            }
            Block::Table(t) => table(h, t),
            Block::Figures(figs) => {
                for f in figs {
                    figure(h, f, dir);
                }
            }
            Block::Spacer => {}
        }
    }
}

fn table(h: &mut String, t: &Table) {
    h.push_str("<table>\n<tr>");
    for c in &t.columns {
        let _ = write!(h, "<th>{}</th>", inline(c));
    }
    h.push_str("</tr>\n");
    for r in &t.rows {
        h.push_str("<tr>");
        for c in r {
            let _ = write!(h, "<td>{}</td>", inline(c));
        }
        h.push_str("</tr>\n");
    }
    h.push_str("</table>\n");
}

fn figure(h: &mut String, f: &Figure, dir: &Path) {
    match std::fs::read(dir.join(&f.file)) {
        Ok(png) => {
            let _ = writeln!(
                h,
                "<figure data-file=\"{}\"><img alt=\"{}\" src=\"data:image/png;base64,{}\">\
                 <figcaption>{} (<code>{}</code>)</figcaption></figure>",
                escape(&f.file),
                escape(&f.title),
                base64::engine::general_purpose::STANDARD.encode(png),
                inline(&f.title),
                escape(&f.file)
            );
        }
        Err(e) => {
            let _ = writeln!(
                h,
                "<p class=\"missing\">figure <code>{}</code> missing: {}</p>",
                escape(&f.file),
                escape(&e.to_string())
            );
        }
    }
}

/// HTML-escape `s` (text and attribute values).
pub fn escape(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => o.push_str("&amp;"),
            '<' => o.push_str("&lt;"),
            '>' => o.push_str("&gt;"),
            '"' => o.push_str("&quot;"),
            _ => o.push(c),
        }
    }
    o
}

/// Inline Markdown → HTML: `**bold**` and `` `code` `` (unpaired markers stay as text), the rest
/// escaped.
pub fn inline(s: &str) -> String {
    let mut o = String::with_capacity(s.len());
    let mut rest = s;
    while !rest.is_empty() {
        let (marker, tag) = match (rest.find("**"), rest.find('`')) {
            (Some(b), Some(c)) if c < b => ("`", "code"),
            (Some(_), _) => ("**", "strong"),
            (None, Some(_)) => ("`", "code"),
            (None, None) => break,
        };
        let open = rest.find(marker).unwrap_or(rest.len());
        let after = &rest[open + marker.len()..];
        match after.find(marker) {
            Some(close) => {
                o.push_str(&escape(&rest[..open]));
                let _ = write!(o, "<{tag}>{}</{tag}>", escape(&after[..close]));
                rest = &after[close + marker.len()..];
            }
            None => {
                o.push_str(&escape(&rest[..open + marker.len()]));
                rest = after;
            }
        }
    }
    o.push_str(&escape(rest));
    o
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::{Finding, Section};

    #[test]
    fn inline_markup_and_escaping() {
        assert_eq!(
            inline("a **b** `c<d>` e"),
            "a <strong>b</strong> <code>c&lt;d&gt;</code> e"
        );
        assert_eq!(inline("x ** y"), "x ** y");
        assert_eq!(inline("`a ** b`"), "<code>a ** b</code>");
        assert_eq!(inline("R&D <x>"), "R&amp;D &lt;x&gt;");
    }

    #[test]
    fn figures_are_embedded_and_missing_ones_marked() {
        let dir = std::env::temp_dir().join(format!("report-html-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("a.png"), [0x89, b'P', b'N', b'G']).unwrap();
        let mut s = Section::new("S <1>");
        s.figures(vec![Figure::new("a.png", "A"), Figure::new("b.png", "B")]);
        let r = Report {
            title: "T".into(),
            findings: Some(Findings {
                title: "F".into(),
                rows: vec![Finding {
                    figure: "f".into(),
                    claim: "c".into(),
                    observed: "o".into(),
                    verdict: Verdict::Agrees,
                }],
            }),
            sections: vec![s],
            ..Report::default()
        };
        let h = render(&r, &dir);
        assert!(h.contains("src=\"data:image/png;base64,iVBORw==\""), "{h}");
        assert!(h.contains("class=\"missing\">figure <code>b.png</code>"));
        assert!(h.contains("<h2>S &lt;1&gt;</h2>"));
        assert!(h.contains("<tr class=\"agrees\">"));
        assert!(h.contains("1 agree, 0 differ"));
        std::fs::remove_dir_all(&dir).ok();
    }
}
