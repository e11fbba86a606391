//! The verdict table of a fault matrix: Markdown for people, JUnit XML for CI (one
//! `<testsuite>` per link, one `<testcase>` per case; a failed check is a `<failure>`, a run
//! that could not complete an `<error>`).

use std::fmt::Write as _;

use super::CaseResult;
use crate::report::{Block, Report, Section, Table};

/// Escape text for XML attribute values and character data.
fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            // XML 1.0 has no other control characters.
            c if (c as u32) < 0x20 && !matches!(c, '\n' | '\r' | '\t') => out.push(' '),
            c => out.push(c),
        }
    }
    out
}

/// Escape a Markdown table cell.
fn md_cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

/// The verdict of one result: `pass`, `FAIL` or `ERROR`.
pub fn verdict(r: &CaseResult) -> &'static str {
    match (&r.error, r.passed()) {
        (Some(_), _) => "ERROR",
        (None, true) => "pass",
        (None, false) => "FAIL",
    }
}

/// The links of `results`, in first-seen order.
fn links(results: &[CaseResult]) -> Vec<&str> {
    let mut v: Vec<&str> = Vec::new();
    for r in results {
        if !v.contains(&r.link.as_str()) {
            v.push(&r.link);
        }
    }
    v
}

/// The report as data ([`crate::report`]): the case × link verdict table, then every check of
/// every result. `faults.md` and `report.html` are rendered from it.
pub fn report(scenario: &str, results: &[CaseResult]) -> Report {
    let links = links(results);
    let failed = results.iter().filter(|r| !r.passed()).count();
    let mut matrix = Section::new("Matrix");
    let mut t = Table::new(["case", "what"].into_iter().chain(links.iter().copied()));
    let mut cases: Vec<&str> = Vec::new();
    for r in results {
        if !cases.contains(&r.case.as_str()) {
            cases.push(&r.case);
        }
    }
    for c in &cases {
        let desc = results
            .iter()
            .find(|r| r.case == *c)
            .map_or("", |r| &r.description);
        let mut row = vec![c.to_string(), md_cell(desc)];
        for l in &links {
            let v = results
                .iter()
                .find(|r| r.case == *c && r.link == *l)
                .map_or("—", verdict);
            row.push(v.to_string());
        }
        t.row(row);
    }
    matrix.table(t);
    let mut checks = Section::new("Checks");
    for r in results {
        checks.paragraph(format!(
            "**{} on {}: {}** ({:.2} s)",
            r.case,
            r.link,
            verdict(r),
            r.wall_s
        ));
        let mut items: Vec<String> = r
            .error
            .iter()
            .map(|e| format!("error: {}", md_cell(&e.to_string())))
            .collect();
        for c in &r.checks {
            let mark = if c.passed { "pass" } else { "FAIL" };
            items.push(format!(
                "{mark}: expected {}; observed {}",
                c.expected, c.observed
            ));
        }
        if !items.is_empty() {
            checks.blocks.push(Block::Bullets(items));
        }
    }
    Report {
        title: format!("Fault matrix: {}", md_cell(scenario)),
        preamble: vec![Block::Paragraph(format!(
            "{} runs, {} passed, {} failed.",
            results.len(),
            results.len() - failed,
            failed
        ))],
        findings: None,
        sections: vec![matrix, checks],
        footer: None,
    }
}

/// The JUnit XML report.
pub fn junit(results: &[CaseResult]) -> String {
    let links = links(results);
    let count = |rs: &[&CaseResult], f: fn(&CaseResult) -> bool| rs.iter().filter(|r| f(r)).count();
    let is_error = |r: &CaseResult| r.error.is_some();
    let is_failure = |r: &CaseResult| r.error.is_none() && !r.passed();
    let all: Vec<&CaseResult> = results.iter().collect();
    let mut s = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<testsuites name=\"host-sim faults\" tests=\"{}\" failures=\"{}\" errors=\"{}\" time=\"{:.3}\">\n",
        all.len(),
        count(&all, is_failure),
        count(&all, is_error),
        results.iter().map(|r| r.wall_s).sum::<f64>()
    );
    for l in links {
        let rs: Vec<&CaseResult> = results.iter().filter(|r| r.link == l).collect();
        let _ = writeln!(
            s,
            "  <testsuite name=\"faults.{}\" tests=\"{}\" failures=\"{}\" errors=\"{}\" time=\"{:.3}\">",
            xml_escape(l),
            rs.len(),
            count(&rs, is_failure),
            count(&rs, is_error),
            rs.iter().map(|r| r.wall_s).sum::<f64>()
        );
        for r in rs {
            testcase(&mut s, r);
        }
        s.push_str("  </testsuite>\n");
    }
    s.push_str("</testsuites>\n");
    s
}

fn testcase(s: &mut String, r: &CaseResult) {
    let _ = write!(
        s,
        "    <testcase classname=\"faults.{}\" name=\"{}\" time=\"{:.3}\">",
        xml_escape(&r.link),
        xml_escape(&r.case),
        r.wall_s
    );
    let checks: String = r
        .checks
        .iter()
        .map(|c| {
            let mark = if c.passed { "pass" } else { "FAIL" };
            format!("{mark}: expected {}; observed {}\n", c.expected, c.observed)
        })
        .collect();
    if let Some(e) = &r.error {
        let _ = write!(
            s,
            "\n      <error message=\"{}\"/>\n    ",
            xml_escape(&e.to_string())
        );
    } else if !r.passed() {
        let first = r.checks.iter().find(|c| !c.passed);
        let msg = first.map_or(String::new(), |c| {
            format!("expected {}; observed {}", c.expected, c.observed)
        });
        let _ = write!(
            s,
            "\n      <failure message=\"{}\">{}</failure>\n    ",
            xml_escape(&msg),
            xml_escape(&checks)
        );
    } else {
        let _ = write!(
            s,
            "\n      <system-out>{}</system-out>\n    ",
            xml_escape(&checks)
        );
    }
    s.push_str("</testcase>\n");
}
