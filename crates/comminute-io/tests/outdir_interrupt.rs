//! The interrupt handler's removal of the staging folders (its own process: it removes every
//! staging folder of the process).

use comminute_io::outdir::{OutputDir, remove_all_staging};

#[test]
fn an_interrupt_removes_every_staging_folder() {
    let root = tempfile::tempdir().unwrap();
    let a = OutputDir::begin(&root.path().join("a"), &[], &[]).unwrap();
    let b = OutputDir::begin(&root.path().join("b"), &[], &[]).unwrap();
    std::fs::write(a.path().join("x.csv"), "1\n").unwrap();
    let (sa, sb) = (a.path().to_path_buf(), b.path().to_path_buf());
    assert!(sa.is_dir() && sb.is_dir());
    remove_all_staging();
    assert!(!sa.exists() && !sb.exists());
    assert_eq!(std::fs::read_dir(root.path()).unwrap().count(), 0);
    drop((a, b));
}
