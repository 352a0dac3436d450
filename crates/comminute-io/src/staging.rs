//! What this process is writing, for an interrupt: the staging folders of the output folders
//! being written ([`crate::outdir`]) and the temporary files of atomic writes under way
//! ([`crate::atomic`]), and whether the run is being interrupted.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

/// Staging folders of the runs in progress in this process, and the temporary files of atomic
/// writes under way, removed by [`remove_all_staging`].
static STAGING: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

pub(crate) fn register(p: &Path) {
    if let Ok(mut v) = STAGING.lock() {
        v.push(p.to_path_buf());
    }
}

pub(crate) fn unregister(p: &Path) {
    if let Ok(mut v) = STAGING.lock() {
        v.retain(|q| q != p);
    }
}

/// Removes the staging folders of every output folder of this process still being written, and
/// the temporary files of atomic writes under way (for an interrupt handler: after it, no
/// partial output is left behind).
///
/// New atomic writes are refused from the first call on ([`interrupted`]), and the removal is
/// tried again while a write that had begun still adds a file to a folder being removed.
pub fn remove_all_staging() {
    INTERRUPTED.store(true, std::sync::atomic::Ordering::SeqCst);
    let paths = STAGING.lock().map(|v| v.clone()).unwrap_or_default();
    for _ in 0..50 {
        for p in &paths {
            if p.is_dir() {
                let _ = std::fs::remove_dir_all(p);
            } else {
                let _ = std::fs::remove_file(p);
            }
        }
        if paths.iter().all(|p| !p.exists()) {
            return;
        }
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
}

static INTERRUPTED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Whether [`remove_all_staging`] has been called (the run is being interrupted): writers stop.
pub fn interrupted() -> bool {
    INTERRUPTED.load(std::sync::atomic::Ordering::SeqCst)
}
