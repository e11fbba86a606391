//! `--can-log FILE`: every frame of a CAN link, in the `candump -L` log format of can-utils.
//!
//! One line per frame: `(seconds.micro) iface ID#HEX` for a classic data frame and
//! `(seconds.micro) iface ID##<flags>HEX` for a CAN FD frame, where `ID` is 3 hex digits for a
//! standard and 8 for an extended identifier, `HEX` the payload in upper-case hex, and `<flags>`
//! one hex digit: BRS = 1, ESI = 2, FDF = 4. FDF is always set on FD frames, as `candump -L`
//! prints them on the Linux 6.x kernels (the vcan guest's `candump` writes `##5` for an FD frame
//! with BRS), so a log written here and one recorded by `candump` on the same bus agree line
//! for line apart from the time stamps. `cantools` and `python-can` read either.
//!
//! The writer is buffered; a write error is reported once with the file name and the log is then
//! closed, so a full disk never stops a closed-loop run (the run records it in its result).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use embedded_can::{Frame, Id};

/// The FD part of a frame: `None` for classic CAN, `Some` for CAN FD with its flags.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FdFlags {
    /// Bit-rate switch: the data phase runs at the data bit rate.
    pub brs: bool,
    /// Error-state indicator of the sender.
    pub esi: bool,
}

impl FdFlags {
    /// The candump `<flags>` digit: BRS = 1, ESI = 2, FDF = 4 (always set, see the module doc).
    pub fn nibble(self) -> u8 {
        4 | u8::from(self.brs) | (u8::from(self.esi) << 1)
    }
}

/// Format one frame as a `candump -L` line (without the newline).
///
/// `time` is the time stamp (seconds since the Unix epoch on a real bus, simulated time on
/// `can-loopback`), `fd` says whether the frame is CAN FD and with which flags.
pub fn format_line(
    time: Duration,
    iface: &str,
    id: Id,
    data: &[u8],
    fd: Option<FdFlags>,
) -> String {
    use std::fmt::Write as _;
    let mut line = String::with_capacity(40 + 2 * data.len());
    let _ = write!(
        line,
        "({}.{:06}) {iface} ",
        time.as_secs(),
        time.subsec_micros()
    );
    match id {
        Id::Standard(s) => {
            let _ = write!(line, "{:03X}", s.as_raw());
        }
        Id::Extended(e) => {
            let _ = write!(line, "{:08X}", e.as_raw());
        }
    }
    match fd {
        None => line.push('#'),
        Some(flags) => {
            let _ = write!(line, "##{:X}", flags.nibble());
        }
    }
    for b in data {
        let _ = write!(line, "{b:02X}");
    }
    line
}

/// A CAN log that cannot be written: the file, the operation, the OS error.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{op} CAN log `{}`: {message}", path.display())]
pub struct CanLogError {
    /// The log file.
    pub path: PathBuf,
    /// `cannot create`, `writing`, `flushing`.
    pub op: &'static str,
    /// The OS error's kind.
    pub kind: std::io::ErrorKind,
    /// The OS error's text.
    pub message: String,
}

impl CanLogError {
    fn new(path: &Path, op: &'static str, e: &std::io::Error) -> Self {
        Self {
            path: path.to_path_buf(),
            op,
            kind: e.kind(),
            message: e.to_string(),
        }
    }
}

/// A `candump -L` log file being written.
pub struct CanLog {
    path: PathBuf,
    iface: String,
    out: Option<BufWriter<File>>,
    frames: u64,
    error: Option<CanLogError>,
}

impl CanLog {
    /// Create (truncate) `path`; `iface` is the interface name written on every line
    /// (`vcan0`, or `loop0` for `can-loopback`).
    pub fn create(path: &Path, iface: &str) -> Result<Self, CanLogError> {
        let file = File::create(path).map_err(|e| CanLogError::new(path, "cannot create", &e))?;
        Ok(Self {
            path: path.to_path_buf(),
            iface: iface.to_string(),
            out: Some(BufWriter::with_capacity(1 << 16, file)),
            frames: 0,
            error: None,
        })
    }

    /// Append one frame (see [`format_line`]).
    pub fn record<F: Frame>(&mut self, time: Duration, frame: &F, fd: Option<FdFlags>) {
        self.record_raw(time, frame.id(), frame.data(), fd);
    }

    /// Append one frame given by its parts.
    pub fn record_raw(&mut self, time: Duration, id: Id, data: &[u8], fd: Option<FdFlags>) {
        let Some(out) = self.out.as_mut() else {
            return;
        };
        let line = format_line(time, &self.iface, id, data, fd);
        if let Err(e) = writeln!(out, "{line}") {
            self.error = Some(CanLogError::new(&self.path, "writing", &e));
            self.out = None;
            return;
        }
        self.frames += 1;
    }

    /// Frames written so far.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// The first write error, if any (the log stopped there).
    pub fn error(&self) -> Option<&CanLogError> {
        self.error.as_ref()
    }

    /// Flush to disk; returns the first error of the whole log, if any.
    pub fn flush(&mut self) -> Result<(), CanLogError> {
        if let Some(out) = self.out.as_mut()
            && let Err(e) = out.flush()
        {
            self.error = Some(CanLogError::new(&self.path, "flushing", &e));
            self.out = None;
        }
        match &self.error {
            Some(e) => Err(e.clone()),
            None => Ok(()),
        }
    }
}

impl Drop for CanLog {
    fn drop(&mut self) {
        let _ = self.flush();
    }
}

/// The wall clock as a candump time stamp (seconds since the Unix epoch).
pub fn wall_clock() -> Duration {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use embedded_can::{ExtendedId, StandardId};

    fn sid(raw: u16) -> Id {
        match StandardId::new(raw) {
            Some(s) => Id::Standard(s),
            None => Id::Standard(StandardId::ZERO),
        }
    }

    #[test]
    fn classic_line_matches_candump() {
        // The exact line candump -L printed for `cansend vcan0 123#DEADBEEF0102` in the guest.
        let t = Duration::new(1_797_054_465, 653_016_000);
        let line = format_line(
            t,
            "vcan0",
            sid(0x123),
            &[0xDE, 0xAD, 0xBE, 0xEF, 1, 2],
            None,
        );
        assert_eq!(line, "(1797054465.653016) vcan0 123#DEADBEEF0102");
    }

    #[test]
    fn fd_line_matches_candump() {
        // candump -L in the guest for `cansend vcan0 1A5##1000102…0F` (FD, BRS) and an
        // extended FD frame with BRS + ESI.
        let t = Duration::new(1_797_054_465, 728_081_000);
        let data: Vec<u8> = (0..16).collect();
        let fd = Some(FdFlags {
            brs: true,
            esi: false,
        });
        assert_eq!(
            format_line(t, "vcan0", sid(0x1A5), &data, fd),
            "(1797054465.728081) vcan0 1A5##5000102030405060708090A0B0C0D0E0F"
        );
        let ext = ExtendedId::new(0x1234_5678)
            .map(Id::Extended)
            .unwrap_or(sid(0));
        let fd2 = Some(FdFlags {
            brs: true,
            esi: true,
        });
        assert_eq!(
            format_line(t, "vcan0", ext, &[0xAA, 0xBB], fd2),
            "(1797054465.728081) vcan0 12345678##7AABB"
        );
    }

    #[test]
    fn empty_payload_and_zero_time() {
        assert_eq!(
            format_line(Duration::ZERO, "loop0", sid(0x7FF), &[], None),
            "(0.000000) loop0 7FF#"
        );
    }
}
