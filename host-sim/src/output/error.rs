//! [`WriteError`]: why an output file (a run's data files and plots, a report, a figure) could
//! not be written, with the file and the typed cause.

use std::io;
use std::path::PathBuf;

use plotters::prelude::{BitMapBackend, DrawingAreaErrorKind, DrawingBackend};

/// A plotters drawing error of the PNG backend (typed, `Send + Sync`).
pub type PlotError = DrawingAreaErrorKind<<BitMapBackend<'static> as DrawingBackend>::ErrorType>;

/// Why an output could not be written (or its directory used). The cause is the `source`.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// A file operation on `path` failed: "`action` `path`".
    #[error("{action} `{}`", path.display())]
    Io {
        /// What was done, e.g. `cannot create`.
        action: &'static str,
        /// The file or directory.
        path: PathBuf,
        /// The cause.
        #[source]
        source: io::Error,
    },
    /// A file operation on an output named by its file name only, e.g. `cannot sync
    /// timeseries.csv`.
    #[error("{action}")]
    Named {
        /// What was done, with the output's name.
        action: &'static str,
        /// The cause.
        #[source]
        source: io::Error,
    },
    /// An I/O error without more context (flushing a caller's writer).
    #[error(transparent)]
    Flush(io::Error),
    /// A complete temporary file could not be renamed into place.
    #[error("cannot rename `{}` to `{}`", from.display(), to.display())]
    Rename {
        /// The temporary file.
        from: PathBuf,
        /// Its final name.
        to: PathBuf,
        /// The cause.
        #[source]
        source: io::Error,
    },
    /// The MCAP writer failed (`samples.mcap`).
    #[error("samples.mcap")]
    Mcap(#[source] mcap::McapError),
    /// A CSV file could not be created.
    #[error("cannot write `{}`", path.display())]
    CsvCreate {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: csv::Error,
    },
    /// A CSV record could not be written.
    #[error(transparent)]
    Csv(#[from] csv::Error),
    /// A message of `samples.mcap` could not be encoded as JSON.
    #[error(transparent)]
    Encode(#[from] serde_json::Error),
    /// A file could not be serialised, e.g. `summary.json`.
    #[error("serialising {what}")]
    Json {
        /// The file.
        what: &'static str,
        /// The cause.
        #[source]
        source: serde_json::Error,
    },
    /// Drawing a run's PNG plot failed (the backend's error in its `Debug` form).
    #[error("plot `{}`: {error:?}", path.display())]
    Plot {
        /// The PNG (its temporary name).
        path: PathBuf,
        /// The drawing error.
        error: PlotError,
    },
    /// Drawing a report figure failed.
    #[error("{0}")]
    Figure(PlotError),
    /// A report figure had no finite point.
    #[error("{}: nothing to plot", .0.display())]
    NothingToPlot(PathBuf),
    /// An output path with no file name.
    #[error("`{}` is not a file name", .0.display())]
    NotAFileName(PathBuf),
    /// [`super::stream::Streamer::finish`] before [`super::stream::Streamer::open`].
    #[error("the output files were never opened")]
    NeverOpened,
    /// The output writer thread panicked.
    #[error("the output writer thread panicked")]
    WriterPanicked,
    /// The output writer thread stopped taking rows.
    #[error("the output writer stopped (see the error after the run)")]
    WriterStopped,
    /// An output (`what`: `--out`, `output`, `--can-log`) is a symlink.
    #[error("{what} `{}` is a symlink: outputs never follow one", path.display())]
    Symlink {
        /// Which output.
        what: &'static str,
        /// Its path.
        path: PathBuf,
    },
    /// An output file is one of the inputs.
    #[error(
        "{what} `{}` is the input file `{}`: refusing to overwrite an input",
        path.display(),
        input.display()
    )]
    IsInput {
        /// Which output.
        what: &'static str,
        /// Its path.
        path: PathBuf,
        /// The input it is.
        input: PathBuf,
    },
    /// With `--force`: one of the files to remove is an input.
    #[error("output `{}` is the input `{}`", path.display(), input.display())]
    ForceIsInput {
        /// The output file.
        path: PathBuf,
        /// The input it is.
        input: PathBuf,
    },
    /// `--out` exists and is not a directory.
    #[error("--out `{}` exists and is not a directory", .0.display())]
    NotADirectory(PathBuf),
    /// `--out` is not empty and `--force` was not given.
    #[error(
        "--out `{}` is not empty ({}): give a new or empty directory, or --force to remove the \
         files host-sim writes there",
        path.display(),
        first_entries(entries)
    )]
    NotEmpty {
        /// The directory.
        path: PathBuf,
        /// Its entries, sorted.
        entries: Vec<String>,
    },
}

/// The first five of `entries`, then `, …` if there are more.
fn first_entries(entries: &[String]) -> String {
    let mut s = entries
        .iter()
        .take(5)
        .cloned()
        .collect::<Vec<_>>()
        .join(", ");
    if entries.len() > 5 {
        s.push_str(", …");
    }
    s
}

impl WriteError {
    /// `action` on `path` failed with `source`.
    pub fn io(action: &'static str, path: impl Into<PathBuf>, source: io::Error) -> Self {
        Self::Io {
            action,
            path: path.into(),
            source,
        }
    }
}
