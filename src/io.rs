//! Atomic file output, shared by every file writer of the library (CSV
//! trajectories and solutions, SVG plots).
//!
//! A file is written to a temporary file in the target's directory, flushed
//! and synced to disk, then renamed over the target. A rename within one
//! directory replaces the target in one step, so a reader sees either the old
//! file or the complete new one, never a partial write; on any error the
//! temporary file is removed and the old file is left as it was.

use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Distinguishes the temporary files of concurrent writes in one process.
static SEQUENCE: AtomicU64 = AtomicU64::new(0);

/// Write `path` atomically with `write`, which gets a buffered writer of the
/// temporary file. Errors of `write`, of the flush, the sync or the rename are
/// returned after the temporary file is removed; the caller names `path` in
/// its own error.
pub(crate) fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
) -> io::Result<()> {
    let temp = temp_path(path)?;
    let file = OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&temp)?;
    let result = (|| {
        let mut w = BufWriter::new(file);
        write(&mut w)?;
        w.flush()?;
        let file = w.into_inner().map_err(io::IntoInnerError::into_error)?;
        file.sync_all()?;
        std::fs::rename(&temp, path)
    })();
    if result.is_err() {
        // The write already failed; a leftover temporary is all that remains
        // to clean up, and its removal error would hide the real one.
        let _ = std::fs::remove_file(&temp);
    }
    result
}

/// Write a CSV file atomically ([`write_atomic`]) through [`csv::Writer`]:
/// the `header` record, then `rows` records, `fill(k, record)` writing the
/// fields of row k.
pub(crate) fn write_csv<'h>(
    path: &Path,
    header: impl IntoIterator<Item = &'h str>,
    rows: usize,
    mut fill: impl FnMut(usize, &mut CsvRecord) -> csv::Result<()>,
) -> io::Result<()> {
    write_atomic(path, |w| {
        let mut csv = csv::Writer::from_writer(w);
        csv.write_record(header)?;
        let mut record = CsvRecord {
            csv,
            text: String::new(),
        };
        for k in 0..rows {
            fill(k, &mut record)?;
            // An empty record after `write_field`s ends the current one.
            record.csv.write_record(None::<&[u8]>)?;
        }
        record.csv.flush()
    })
}

/// The record being written by [`write_csv`], with one text buffer reused for
/// every field.
pub(crate) struct CsvRecord<'a> {
    csv: csv::Writer<&'a mut BufWriter<File>>,
    text: String,
}

impl CsvRecord<'_> {
    /// Append a field: `value`'s `Display` text.
    pub(crate) fn field(&mut self, value: impl std::fmt::Display) -> csv::Result<()> {
        use std::fmt::Write as _;
        self.text.clear();
        // Writing into a String cannot fail.
        let _ = write!(self.text, "{value}");
        self.csv.write_field(&self.text)
    }
}

/// `<dir>/.<name>.<pid>.<n>.tmp` next to `path`, so that the rename stays
/// within one file system.
fn temp_path(path: &Path) -> io::Result<PathBuf> {
    let name = path.file_name().ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            "the path names no file (it ends in `..` or is a root)",
        )
    })?;
    let n = SEQUENCE.fetch_add(1, Ordering::Relaxed);
    let mut temp = std::ffi::OsString::from(".");
    temp.push(name);
    temp.push(format!(".{}.{n}.tmp", std::process::id()));
    Ok(path.with_file_name(temp))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A folder removed when the guard drops, also when the test fails.
    fn scratch(name: &str) -> tempfile::TempDir {
        tempfile::Builder::new().prefix(name).tempdir().unwrap()
    }

    fn entries(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn writes_and_replaces() {
        let guard = scratch("replace");
        let dir = guard.path();
        let path = dir.join("a.csv");
        write_atomic(&path, |w| w.write_all(b"old\n")).unwrap();
        write_atomic(&path, |w| w.write_all(b"new\n")).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "new\n");
        assert_eq!(entries(dir), ["a.csv"]);
    }

    #[test]
    fn a_failing_write_keeps_the_old_file_and_leaves_no_temporary() {
        let guard = scratch("fail");
        let dir = guard.path();
        let path = dir.join("a.csv");
        std::fs::write(&path, "old\n").unwrap();
        let e = write_atomic(&path, |w| {
            w.write_all(b"half a fi")?;
            Err(io::Error::other("disk full"))
        })
        .unwrap_err();
        assert_eq!(e.to_string(), "disk full");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old\n");
        assert_eq!(entries(dir), ["a.csv"]);
    }

    #[test]
    fn a_missing_directory_is_an_error() {
        let guard = scratch("missing");
        let path = guard.path().join("no_such_dir/a.csv");
        let e = write_atomic(&path, |w| w.write_all(b"x")).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::NotFound);
    }
}
