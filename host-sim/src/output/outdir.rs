//! The output directory of a run or sweep: checked and tested for writing before the first
//! tick, written only through temporary names (`.partial.<name>`) renamed into place when
//! complete, never through a symlink, never over an input file.
//!
//! A directory is used when it is new or empty. A non-empty one is refused unless `force`,
//! which removes only the files this tool writes there (their names are given by the caller),
//! never anything else.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use super::error::WriteError;

type Result<T, E = WriteError> = std::result::Result<T, E>;

/// Prefix of the temporary name a file is written under until it is complete.
pub const PARTIAL_PREFIX: &str = ".partial.";

/// Write the file `path` through `write` into a temporary name beside it, unique per call (two
/// writers of one file never share it) and ending in the file's own name (so its extension,
/// which picks an image format, stays), then rename it into place: an interrupt never leaves
/// half a file, and a symlink at `path` is replaced, not followed.
pub fn write_via_partial(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let Some(name) = path.file_name() else {
        return Err(WriteError::NotAFileName(path.to_path_buf()));
    };
    let partial = path.with_file_name(format!(
        "{PARTIAL_PREFIX}{}-{n}.{}",
        std::process::id(),
        name.to_string_lossy()
    ));
    write(&partial)?;
    std::fs::rename(&partial, path).map_err(|source| WriteError::Rename {
        from: partial,
        to: path.to_path_buf(),
        source,
    })
}

/// An output directory checked by [`OutDir::prepare`].
#[derive(Clone, Debug)]
pub struct OutDir {
    path: PathBuf,
}

/// Whether `a` and `b` name the same existing file (same device and inode).
fn same_file(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => false,
    }
}

/// Refuse an output file path that is a symlink or names one of `inputs`.
pub fn check_output_file(what: &'static str, path: &Path, inputs: &[&Path]) -> Result<()> {
    if let Ok(m) = std::fs::symlink_metadata(path)
        && m.file_type().is_symlink()
    {
        return Err(WriteError::Symlink {
            what,
            path: path.to_path_buf(),
        });
    }
    if let Some(i) = inputs.iter().find(|i| same_file(path, i)) {
        return Err(WriteError::IsInput {
            what,
            path: path.to_path_buf(),
            input: i.to_path_buf(),
        });
    }
    Ok(())
}

impl OutDir {
    /// Create (if needed) and check `path`: a directory, not a symlink, empty (or, with
    /// `force`, cleared of the files in `own` and of partial files), none of `own` being one of
    /// `inputs`, and writable (a probe file is created and removed).
    pub fn prepare(path: &Path, own: &[&str], force: bool, inputs: &[&Path]) -> Result<Self> {
        if let Ok(m) = std::fs::symlink_metadata(path) {
            if m.file_type().is_symlink() {
                return Err(WriteError::Symlink {
                    what: "--out",
                    path: path.to_path_buf(),
                });
            }
            if !m.is_dir() {
                return Err(WriteError::NotADirectory(path.to_path_buf()));
            }
        }
        std::fs::create_dir_all(path)
            .map_err(|e| WriteError::io("cannot create output directory", path, e))?;
        for name in own {
            let p = path.join(name);
            if force {
                // --force removes a symlink of ours (never its target) unless it leads to an input.
                if let Some(i) = inputs.iter().find(|i| same_file(&p, i)) {
                    return Err(WriteError::ForceIsInput {
                        path: p,
                        input: i.to_path_buf(),
                    });
                }
            } else {
                check_output_file("output", &p, inputs)?;
            }
        }
        let dir = Self {
            path: path.to_path_buf(),
        };
        let entries = dir.entries()?;
        if !entries.is_empty() {
            if !force {
                return Err(WriteError::NotEmpty {
                    path: path.to_path_buf(),
                    entries,
                });
            }
            for e in entries
                .iter()
                .filter(|e| own.contains(&e.as_str()) || e.starts_with(PARTIAL_PREFIX))
            {
                let p = path.join(e);
                std::fs::remove_file(&p)
                    .map_err(|e| WriteError::io("--force: cannot remove", p, e))?;
            }
        }
        dir.probe()?;
        Ok(dir)
    }

    /// A directory whose earlier outputs are kept (`sweep --resume`): the same checks as
    /// [`OutDir::prepare`] except emptiness.
    pub fn reuse(path: &Path, own: &[&str], inputs: &[&Path]) -> Result<Self> {
        if let Ok(m) = std::fs::symlink_metadata(path)
            && m.file_type().is_symlink()
        {
            return Err(WriteError::Symlink {
                what: "--out",
                path: path.to_path_buf(),
            });
        }
        std::fs::create_dir_all(path)
            .map_err(|e| WriteError::io("cannot create output directory", path, e))?;
        for name in own {
            check_output_file("output", &path.join(name), inputs)?;
        }
        let dir = Self {
            path: path.to_path_buf(),
        };
        dir.probe()?;
        Ok(dir)
    }

    /// An existing directory used as it is (the in-memory [`super::write_run`] of tests).
    pub fn existing(path: &Path) -> Result<Self> {
        std::fs::create_dir_all(path)
            .map_err(|e| WriteError::io("cannot create output directory", path, e))?;
        Ok(Self {
            path: path.to_path_buf(),
        })
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn entries(&self) -> Result<Vec<String>> {
        let mut v = Vec::new();
        for e in std::fs::read_dir(&self.path)
            .map_err(|e| WriteError::io("cannot list", &self.path, e))?
        {
            let e = e.map_err(|e| WriteError::io("cannot list", &self.path, e))?;
            v.push(e.file_name().to_string_lossy().into_owned());
        }
        v.sort();
        Ok(v)
    }

    fn probe(&self) -> Result<()> {
        let p = self
            .path
            .join(format!("{PARTIAL_PREFIX}probe-{}", std::process::id()));
        let r = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&p)
            .and_then(|mut f| f.write_all(b"ok"));
        let _ = std::fs::remove_file(&p);
        r.map_err(|e| WriteError::io("cannot write into --out", &self.path, e))
    }

    /// The temporary path `name` is written under.
    pub fn partial_path(&self, name: &str) -> PathBuf {
        self.path.join(format!("{PARTIAL_PREFIX}{name}"))
    }

    /// Create the temporary file of `name` (a stale one is removed first; never followed).
    pub fn create_partial(&self, name: &str) -> Result<(File, PathBuf)> {
        let p = self.partial_path(name);
        let _ = std::fs::remove_file(&p);
        let f = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&p)
            .map_err(|e| WriteError::io("cannot create", &p, e))?;
        Ok((f, p))
    }

    /// Move a complete temporary file into place as `name` (a rename: atomic, and it replaces a
    /// symlink of that name rather than following it).
    pub fn commit(&self, partial: &Path, name: &str) -> Result<PathBuf> {
        let to = self.path.join(name);
        std::fs::rename(partial, &to).map_err(|source| WriteError::Rename {
            from: partial.to_path_buf(),
            to: to.clone(),
            source,
        })?;
        Ok(to)
    }

    /// Write `bytes` as `name` through a temporary file, synced before the rename.
    pub fn write_atomic(&self, name: &str, bytes: &[u8]) -> Result<PathBuf> {
        let (mut f, p) = self.create_partial(name)?;
        f.write_all(bytes)
            .and_then(|()| f.sync_all())
            .map_err(|e| WriteError::io("cannot write", &p, e))?;
        drop(f);
        let to = self.commit(&p, name)?;
        if let Ok(d) = File::open(&self.path) {
            let _ = d.sync_all();
        }
        Ok(to)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("outdir-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn refuses_non_empty_and_force_clears_only_own_files() {
        let d = tmp("force");
        std::fs::create_dir_all(&d).unwrap();
        std::fs::write(d.join("summary.json"), "old").unwrap();
        std::fs::write(d.join("notes.txt"), "mine").unwrap();
        let e = OutDir::prepare(&d, &["summary.json"], false, &[]).unwrap_err();
        assert!(format!("{e:#}").contains("not empty"), "{e:#}");
        OutDir::prepare(&d, &["summary.json"], true, &[]).unwrap();
        assert!(!d.join("summary.json").exists());
        assert_eq!(
            std::fs::read_to_string(d.join("notes.txt")).unwrap(),
            "mine"
        );
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn write_errors_print_the_path_and_the_io_cause_like_anyhow() {
        let d = tmp("gone");
        let dir = OutDir { path: d.clone() };
        let e = dir.create_partial("summary.json").unwrap_err();
        assert!(matches!(e, WriteError::Io { .. }), "{e:?}");
        assert_eq!(
            crate::error_chain(&e),
            format!(
                "cannot create `{}`: {}",
                d.join(".partial.summary.json").display(),
                std::io::Error::from_raw_os_error(2)
            )
        );
    }

    #[test]
    fn commit_replaces_a_symlink_without_following_it() {
        let d = tmp("link");
        let dir = OutDir::prepare(&d, &[], false, &[]).unwrap();
        let target = tmp("link-target");
        std::fs::write(&target, "precious").unwrap();
        std::os::unix::fs::symlink(&target, d.join("summary.json")).unwrap();
        dir.write_atomic("summary.json", b"{}").unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "precious");
        assert_eq!(
            std::fs::read_to_string(d.join("summary.json")).unwrap(),
            "{}"
        );
        let _ = std::fs::remove_dir_all(&d);
        let _ = std::fs::remove_file(&target);
    }
}
