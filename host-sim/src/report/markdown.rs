//! [`Report`] → Markdown. Every block ends with a blank line; tables are GitHub pipe tables.

use std::fmt::Write as _;

use super::{Block, Findings, Report, Table};

/// The whole report as Markdown.
pub fn render(report: &Report) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# {}\n", report.title);
    blocks(&mut md, &report.preamble);
    if let Some(f) = &report.findings {
        md.push_str(&findings(f));
    }
    for s in &report.sections {
        let _ = writeln!(md, "## {}\n", s.title);
        blocks(&mut md, &s.blocks);
    }
    if let Some(footer) = &report.footer {
        let _ = writeln!(md, "\n---\n{footer}");
    }
    md
}

/// The findings table as a Markdown section (heading, table, blank line).
pub fn findings(f: &Findings) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "## {}\n", f.title);
    let mut t = Table::new(["figure", "paper's claim", "this run", "verdict"]);
    for r in &f.rows {
        t.row([
            r.figure.as_str(),
            r.claim.as_str(),
            r.observed.as_str(),
            r.verdict.markdown(),
        ]);
    }
    table(&mut md, &t);
    md
}

fn blocks(md: &mut String, blocks: &[Block]) {
    for b in blocks {
        match b {
            Block::Paragraph(p) => {
                let _ = writeln!(md, "{p}\n");
            }
            Block::Bullets(items) => {
                for i in items {
                    let _ = writeln!(md, "- {i}");
                }
                md.push('\n');
            }
            Block::Table(t) => table(md, t),
            Block::Figures(figs) => {
                for f in figs {
                    let _ = writeln!(md, "![]({})", f.file);
                }
                md.push('\n');
            }
            Block::Spacer => md.push('\n'),
        }
    }
}

fn table(md: &mut String, t: &Table) {
    if !t.continued {
        let _ = writeln!(md, "| {} |", t.columns.join(" | "));
        let _ = writeln!(md, "|{}", "---|".repeat(t.columns.len()));
    }
    for r in &t.rows {
        let _ = writeln!(md, "| {} |", r.join(" | "));
    }
    md.push('\n');
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::{Figure, Finding, Section, Verdict};

    #[test]
    fn layout_of_every_block() {
        let mut s = Section::new("S");
        let mut t = Table::new(["a", "b"]);
        t.row(["1", "2"]);
        s.table(t.clone());
        s.figures(vec![Figure::new("x.png", "X"), Figure::new("y.png", "Y")]);
        t.continued = true;
        s.table(t);
        s.blocks.push(Block::Spacer);
        s.paragraph("p");
        let r = Report {
            title: "T".into(),
            preamble: vec![Block::Bullets(vec!["i".into()])],
            findings: Some(Findings {
                title: "F".into(),
                rows: vec![Finding {
                    figure: "f".into(),
                    claim: "c".into(),
                    observed: "o".into(),
                    verdict: Verdict::Differs,
                }],
            }),
            sections: vec![s],
            footer: Some("end".into()),
        };
        assert_eq!(
            render(&r),
            "# T\n\n- i\n\n## F\n\n| figure | paper's claim | this run | verdict |\n|---|---|---|---|\n\
             | f | c | o | **differs** |\n\n## S\n\n| a | b |\n|---|---|\n| 1 | 2 |\n\n![](x.png)\n![](y.png)\n\n\
             | 1 | 2 |\n\n\np\n\n\n---\nend\n"
        );
    }
}
