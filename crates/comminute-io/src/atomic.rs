//! Atomic output: write to a temporary file beside the target, flush, then rename over it.

use std::io::Write;
use std::path::Path;

use crate::error::IoError;

/// A name part that no other write has at the same time: the process id, a count of this
/// process's writes and the clock's nanoseconds (processes on several machines that share a
/// folder can have the same id).
fn unique_suffix() -> String {
    static WRITES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = WRITES.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let ns = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.subsec_nanos());
    format!("{}-{n}-{ns:09}", std::process::id())
}

/// Writes `contents` to `path` atomically: a reader sees either the old file or the complete
/// new one, never a partial write; the temporary file is removed on an error and, through
/// [`crate::staging::remove_all_staging`], on an interrupt (a killed process leaves a `.tmp` file).
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), IoError> {
    let io_err = |error| IoError::Io { path: path.to_path_buf(), error };
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().ok_or_else(|| io_err(std::io::Error::other("not a file path")))?;
    let tmp = dir.join(format!(".{}.{}.tmp", name.to_string_lossy(), unique_suffix()));
    if crate::staging::interrupted() {
        return Err(io_err(std::io::Error::other("interrupted")));
    }
    crate::staging::register(&tmp);
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(contents)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    crate::staging::unregister(&tmp);
    result.map_err(io_err)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_and_replaces() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.csv");
        write_atomic(&p, b"a\n").unwrap();
        write_atomic(&p, b"b\n").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "b\n");
        let leftovers: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(leftovers.len(), 1);
        assert!(write_atomic(&dir.path().join("missing/x.csv"), b"x").is_err());
    }
}
