//! A report as data: a title, a preamble, a findings table (claim, observed, verdict), sections
//! of paragraphs, tables and figures, and a footer. Studies build it; [`markdown`] and [`html`]
//! render it. Nothing here knows about maglevs: `reproduce`, `sweep` and a fault campaign can
//! all hand their results over as a [`Report`] and get `REPORT.md` and a self-contained
//! `report.html` from [`write`].
//!
//! Text fields are inline Markdown (`**bold**`, `` `code` ``); the HTML renderer understands
//! these two and escapes everything else.

pub mod html;
pub mod markdown;

use std::path::{Path, PathBuf};

use crate::output::error::WriteError;

type Result<T, E = WriteError> = std::result::Result<T, E>;

/// A whole report.
#[derive(Clone, Debug, Default)]
pub struct Report {
    /// The `# title`.
    pub title: String,
    /// Blocks between the title and the findings table (what was run, failures).
    pub preamble: Vec<Block>,
    /// The findings table, before the first section (omitted when `None`).
    pub findings: Option<Findings>,
    /// The sections, in order.
    pub sections: Vec<Section>,
    /// A closing line under a rule (`---`), e.g. the total wall time.
    pub footer: Option<String>,
}

/// The table of findings: one row per claim checked.
#[derive(Clone, Debug, Default)]
pub struct Findings {
    /// Its heading.
    pub title: String,
    /// The rows.
    pub rows: Vec<Finding>,
}

/// One claim checked against one run's figures.
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    /// Where the claim comes from (e.g. "Fig. 11", "Table 3 EMS-MG").
    pub figure: String,
    /// The claim, in one line.
    pub claim: String,
    /// What this run found, with its numbers.
    pub observed: String,
    /// Whether they agree.
    pub verdict: Verdict,
}

/// The verdict of a [`Finding`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// The run supports the claim.
    Agrees,
    /// The run contradicts the claim.
    Differs,
    /// Nothing to judge (a figure reported for information).
    Informative,
}

impl Verdict {
    /// `Agrees` when `ok`, else `Differs`.
    pub fn from_bool(ok: bool) -> Self {
        if ok { Self::Agrees } else { Self::Differs }
    }

    /// The verdict as inline Markdown, as it appears in the findings table.
    pub fn markdown(self) -> &'static str {
        match self {
            Self::Agrees => "**agrees**",
            Self::Differs => "**differs**",
            Self::Informative => "—",
        }
    }
}

/// A `## section`.
#[derive(Clone, Debug, Default)]
pub struct Section {
    /// Its heading.
    pub title: String,
    /// Its content, in order.
    pub blocks: Vec<Block>,
}

impl Section {
    /// An empty section titled `title`.
    pub fn new(title: impl Into<String>) -> Self {
        Self {
            title: title.into(),
            blocks: Vec::new(),
        }
    }

    /// Append a paragraph.
    pub fn paragraph(&mut self, text: impl Into<String>) {
        self.blocks.push(Block::Paragraph(text.into()));
    }

    /// Append a row of figures.
    pub fn figures(&mut self, figures: Vec<Figure>) {
        self.blocks.push(Block::Figures(figures));
    }

    /// Append a table.
    pub fn table(&mut self, table: Table) {
        self.blocks.push(Block::Table(table));
    }
}

/// One piece of a section.
#[derive(Clone, Debug, PartialEq)]
pub enum Block {
    /// A paragraph of inline Markdown.
    Paragraph(String),
    /// A bulleted list.
    Bullets(Vec<String>),
    /// A table.
    Table(Table),
    /// Figures shown one after the other.
    Figures(Vec<Figure>),
    /// An extra blank line in the Markdown (the HTML ignores it). It keeps `REPORT.md` byte for
    /// byte what `reproduce` wrote before the report became data; drop it with that guarantee.
    Spacer,
}

/// A table of text cells.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Table {
    /// Column headings.
    pub columns: Vec<String>,
    /// Rows of cells (inline Markdown), as many as `columns`.
    pub rows: Vec<Vec<String>>,
    /// This table continues the previous one (same columns, split by a figure): the Markdown
    /// omits its heading row, the HTML repeats it.
    pub continued: bool,
}

impl Table {
    /// An empty table with these column headings.
    pub fn new<S: Into<String>>(columns: impl IntoIterator<Item = S>) -> Self {
        Self {
            columns: columns.into_iter().map(Into::into).collect(),
            rows: Vec::new(),
            continued: false,
        }
    }

    /// Append a row.
    pub fn row<S: Into<String>>(&mut self, cells: impl IntoIterator<Item = S>) {
        self.rows.push(cells.into_iter().map(Into::into).collect());
    }
}

/// A figure: a PNG in the report's directory.
#[derive(Clone, Debug, PartialEq)]
pub struct Figure {
    /// File name relative to the report's directory (e.g. `fig11-av-v-nowind.png`).
    pub file: String,
    /// Its title (the HTML's caption and alt text; the Markdown shows the image only).
    pub title: String,
}

impl Figure {
    /// A figure at `file` titled `title`.
    pub fn new(file: impl Into<String>, title: impl Into<String>) -> Self {
        Self {
            file: file.into(),
            title: title.into(),
        }
    }
}

/// Where [`write`] put the report.
#[derive(Clone, Debug)]
pub struct Written {
    /// The Markdown file.
    pub markdown: PathBuf,
    /// The self-contained HTML file.
    pub html: PathBuf,
}

/// Write `report` into `dir` as `md_name` (Markdown) and `report.html` (figures read from `dir`
/// and embedded). Returns the paths.
pub fn write(report: &Report, dir: &Path, md_name: &str) -> Result<Written> {
    let markdown = dir.join(md_name);
    write_atomic(&markdown, markdown::render(report).as_bytes())?;
    let html = dir.join("report.html");
    write_atomic(&html, html::render(report, dir).as_bytes())?;
    Ok(Written { markdown, html })
}

/// Write `bytes` to `path` through a temporary name renamed into place
/// ([`crate::output::outdir::write_via_partial`]).
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    crate::output::outdir::write_via_partial(path, |partial| {
        std::fs::write(partial, bytes).map_err(|e| WriteError::io("cannot write", partial, e))
    })
}
