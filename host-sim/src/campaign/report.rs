//! The merged campaign's outputs: `campaign.csv` (every case, case order), `percentiles.csv`,
//! `a_v_max-bands.png` (a_v,max percentile bands against speed) and `report.md` /
//! `report.html` (self-contained, figure embedded).

use std::fmt::Write as _;
use std::path::Path;

use crate::output::error::WriteError;

type Result<T, E = WriteError> = std::result::Result<T, E>;
use base64::Engine as _;

use super::merge::Merged;
use super::stats::{Cells, GroupStats, PERCENTILES, cells, header, to_csv};
use crate::figures::{Reference, Series, line_chart};

/// The files a merge writes, relative to the campaign directory.
pub const FILES: &[&str] = &[
    "campaign.csv",
    "percentiles.csv",
    "a_v_max-bands.png",
    "report.md",
    "report.html",
];

/// Write every output of a merged campaign into `dir` (each under a temporary name, then
/// renamed, so a reader never sees half a file).
pub fn write_all(dir: &Path, merged: &Merged, groups: &[GroupStats]) -> Result<()> {
    write_atomic(&dir.join("campaign.csv"), &merged.table_bytes())?;
    write_atomic(&dir.join("percentiles.csv"), to_csv(groups).as_bytes())?;
    let png = dir.join("a_v_max-bands.png");
    let plotted = plot_bands(&png, &merged.manifest.campaign, groups)?;
    let md = markdown(merged, groups, plotted);
    write_atomic(&dir.join("report.md"), md.as_bytes())?;
    let html = html(merged, groups, plotted.then_some(png.as_path()))?;
    write_atomic(&dir.join("report.html"), html.as_bytes())?;
    Ok(())
}

fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("partial");
    std::fs::write(&tmp, bytes).map_err(|e| WriteError::io("cannot write", &tmp, e))?;
    std::fs::rename(&tmp, path).map_err(|e| WriteError::io("cannot write", path, e))
}

/// a_v,max percentiles against `speed_kmh`, one set of curves per remaining identity; false
/// (and no file) when the campaign has no speed axis.
fn plot_bands(path: &Path, name: &str, groups: &[GroupStats]) -> Result<bool> {
    // (identity, one (speed, a_v,max) curve per percentile)
    type Curves = (String, Vec<Vec<(f64, f64)>>);
    let mut curves: Vec<Curves> = Vec::new();
    for g in groups {
        let Some(v) = g
            .key
            .iter()
            .find(|(k, _)| k == "speed_kmh")
            .and_then(|(_, v)| v.parse::<f64>().ok())
        else {
            return Ok(false);
        };
        let label: Vec<&str> = g
            .key
            .iter()
            .filter(|(k, _)| k != "speed_kmh")
            .map(|(_, v)| v.as_str())
            .collect();
        let label = label.join(" ");
        let idx = match curves.iter().position(|(l, _)| *l == label) {
            Some(i) => i,
            None => {
                curves.push((label, vec![Vec::new(); g.a_v_max_mps2.len()]));
                curves.len() - 1
            }
        };
        for (j, a) in g.a_v_max_mps2.iter().enumerate() {
            curves[idx].1[j].push((v, *a));
        }
    }
    let names: Vec<String> = PERCENTILES
        .iter()
        .map(|p| format!("p{p}"))
        .chain(["max".to_string()])
        .collect();
    let series: Vec<Series> = curves
        .into_iter()
        .flat_map(|(label, per)| {
            let names = names.clone();
            per.into_iter()
                .zip(names)
                .map(move |(pts, n)| Series::new(format!("{label} {n}"), pts))
        })
        .collect();
    line_chart(
        path,
        &format!("{name}: a_v,max percentiles across seeds against speed (Eq. 31)"),
        "v [km/h]",
        "a_v,max [m/s²]",
        &series,
        Some(&Reference {
            label: "0.05 g ride comfort".into(),
            y: 0.05 * maglev_shared::GRAVITY_MPS2,
        }),
    )?;
    Ok(true)
}

fn table_rows(groups: &[GroupStats]) -> (Vec<String>, Vec<Vec<String>>) {
    let head = header(groups, Cells::Report);
    let rows = groups.iter().map(|g| cells(g, Cells::Report)).collect();
    (head, rows)
}

fn markdown(m: &Merged, groups: &[GroupStats], plotted: bool) -> String {
    let mut s = String::new();
    let man = &m.manifest;
    let _ = writeln!(s, "# Campaign `{}`\n", man.campaign);
    let _ = writeln!(
        s,
        "{} cases from {} shard(s), spec digest `{}`, {}.\n",
        man.case_count,
        m.shards.len(),
        man.digest,
        man.program
    );
    let _ = writeln!(
        s,
        "Groups: cases that differ only in their seed. a_v,max per Eq. 31; percentiles linear between ranks.\n"
    );
    let (head, rows) = table_rows(groups);
    let _ = writeln!(s, "| {} |", head.join(" | "));
    let _ = writeln!(s, "|{}|", vec!["---"; head.len()].join("|"));
    for r in rows {
        let _ = writeln!(s, "| {} |", r.join(" | "));
    }
    if plotted {
        let _ = writeln!(s, "\n![a_v,max percentile bands](a_v_max-bands.png)");
    }
    s
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn html(m: &Merged, groups: &[GroupStats], png: Option<&Path>) -> Result<String> {
    let man = &m.manifest;
    let mut s = String::from("<!doctype html><html><head><meta charset=\"utf-8\"><title>");
    let _ = write!(
        s,
        "Campaign {}</title><style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse}}td,th{{border:1px solid #999;padding:2px 6px;text-align:right}}</style></head><body>",
        esc(&man.campaign)
    );
    let _ = write!(
        s,
        "<h1>Campaign {}</h1><p>{} cases from {} shard(s), spec digest <code>{}</code>, {}.</p>",
        esc(&man.campaign),
        man.case_count,
        m.shards.len(),
        esc(&man.digest),
        esc(&man.program)
    );
    let (head, rows) = table_rows(groups);
    s.push_str("<table><tr>");
    for h in head {
        let _ = write!(s, "<th>{}</th>", esc(&h));
    }
    s.push_str("</tr>");
    for r in rows {
        s.push_str("<tr>");
        for c in r {
            let _ = write!(s, "<td>{}</td>", esc(&c));
        }
        s.push_str("</tr>");
    }
    s.push_str("</table>");
    if let Some(p) = png {
        let bytes = std::fs::read(p).map_err(|e| WriteError::io("cannot read", p, e))?;
        let b64 = base64::engine::general_purpose::STANDARD.encode(bytes);
        let _ = write!(
            s,
            "<h2>a_v,max percentile bands</h2><img alt=\"a_v,max percentile bands\" src=\"data:image/png;base64,{b64}\">"
        );
    }
    s.push_str("</body></html>\n");
    Ok(s)
}
