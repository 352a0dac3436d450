//! Output folders that are complete or plainly not.
//!
//! A run that writes a folder of results (`--out DIR`) writes them into a staging folder beside
//! it, `.DIR.partial-PID`, and only when every file is written does it put the manifest
//! [`MANIFEST`] in and rename the staging folder to `DIR`. So:
//!
//! - a folder named `DIR` is always the whole output of one finished run: its manifest lists
//!   every file with its size, and `comminute-run.json` is the last file written;
//! - a run that fails or is interrupted leaves `DIR` as it was (the earlier run's output, or
//!   nothing); the staging folder is removed on an error and on Ctrl-C ([`remove_all_staging`]),
//!   and one left by a killed process is removed by the next run into the same folder;
//! - the files of an earlier run in `DIR` are replaced as a whole, never mixed with the new ones
//!   (no stale VTK snapshots beside new ones), except the entries the run names to keep (a DEM
//!   cache), which move into the new folder, and what it carries over on purpose
//!   ([`OutputDir::carry_over`]: the snapshots of the runs a resumed run continues);
//! - a folder that exists and is not the output of a run (no manifest, and entries other than
//!   the kept ones) is refused, so `--out .` cannot replace a folder of the user's files;
//! - an input of the run inside the output folder (or the folder itself) is refused, as the
//!   run would replace it;
//! - the staging folder is made before the computing starts, so an output that cannot be
//!   written fails at once, not after hours.
//!
//! To check a folder: it is complete when `comminute-run.json` exists and every file it lists
//! exists with the size it gives ([`verify`]).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub use crate::staging::{interrupted, remove_all_staging};
use crate::staging::{register, unregister};

use serde::{Deserialize, Serialize};

use crate::error::IoError;

/// The manifest's file name, written last into a finished output folder.
pub const MANIFEST: &str = "comminute-run.json";

/// The manifest's format tag.
pub const MANIFEST_FORMAT: &str = "comminute-run-1";

/// The manifest of a finished output folder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`MANIFEST_FORMAT`].
    pub format: String,
    /// The version of comminute that wrote the folder.
    pub comminute_version: String,
    /// The command that wrote it (e.g. `simulate`).
    pub command: String,
    /// Every file of the folder (paths relative to it, `/`-separated) and its size in bytes,
    /// kept entries included, the manifest excluded.
    pub files: BTreeMap<String, u64>,
}

fn out_err(path: &Path, message: impl Into<String>) -> IoError {
    IoError::Output { path: path.to_path_buf(), message: message.into() }
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> IoError + '_ {
    move |error| IoError::Io { path: path.to_path_buf(), error }
}

/// The absolute form of `p` with `.` and `..` resolved through the part of it that exists (the
/// rest appended as written), so that paths that do not exist yet compare too.
fn absolute(p: &Path) -> PathBuf {
    use std::path::Component;
    let abs = std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf());
    // `..` lexically first (the part that does not exist cannot be resolved otherwise).
    let mut lexical = PathBuf::new();
    for c in abs.components() {
        match c {
            Component::ParentDir => {
                lexical.pop();
            }
            Component::CurDir => {}
            c => lexical.push(c.as_os_str()),
        }
    }
    let mut existing = lexical.clone();
    let mut rest = Vec::new();
    loop {
        if let Ok(c) = existing.canonicalize() {
            return rest.iter().rev().fold(c, |acc: PathBuf, part: &std::ffi::OsString| acc.join(part));
        }
        match (existing.file_name().map(|n| n.to_os_string()), existing.parent()) {
            (Some(name), Some(parent)) => {
                rest.push(name);
                existing = parent.to_path_buf();
            }
            _ => return lexical,
        }
    }
}

/// Refuses an output file or folder `output` that is one of the run's `inputs` or, for a
/// folder, holds one of them (the run would replace it).
pub fn check_not_input(output: &Path, inputs: &[&Path], what: &str) -> Result<(), IoError> {
    let out = absolute(output);
    for &i in inputs {
        let inp = absolute(i);
        if inp == out {
            return Err(out_err(
                output,
                format!("the {what} is also an input of the run ({}); write it elsewhere", i.display()),
            ));
        }
        if inp.starts_with(&out) {
            return Err(out_err(
                output,
                format!(
                    "the {what} holds an input of the run ({}), and a finished run replaces the folder; choose \
                     another --out",
                    i.display()
                ),
            ));
        }
    }
    Ok(())
}

/// Whether the process `pid` is alive, where the system tells (Linux `/proc`); `true` elsewhere
/// (a staging folder of a live run is never removed).
fn alive(pid: u32) -> bool {
    let proc = Path::new("/proc");
    if !proc.join("self").exists() {
        return true;
    }
    proc.join(pid.to_string()).exists()
}

/// An output folder being written (see the module doc): write into [`OutputDir::path`], then
/// [`OutputDir::finish`]. Dropped without `finish` (an error), it removes its staging folder.
#[derive(Debug)]
pub struct OutputDir {
    target: PathBuf,
    staging: PathBuf,
    keep: Vec<String>,
    done: bool,
}

impl OutputDir {
    /// Starts writing the output folder `target`: checks that it is not one of `inputs` and
    /// holds none of them, that it is a folder of an earlier run (or absent or empty, or holds
    /// only entries named in `keep`), and makes the staging folder beside it (creating the
    /// parent folders). `keep`: entries of `target` (e.g. `dem-cache`) that live there across
    /// runs and move into the new folder when it is finished.
    pub fn begin(target: &Path, inputs: &[&Path], keep: &[&str]) -> Result<Self, IoError> {
        check_not_input(target, inputs, "output folder")?;
        let name = target
            .file_name()
            .filter(|n| !n.is_empty() && *n != "." && *n != "..")
            .ok_or_else(|| {
                out_err(target, "not a folder name to write to; name the output folder (e.g. --out results)")
            })?
            .to_string_lossy()
            .into_owned();
        if target.exists() {
            if !target.is_dir() {
                return Err(out_err(target, "exists and is not a folder; choose another --out"));
            }
            if !target.join(MANIFEST).is_file() {
                let foreign: Vec<String> = std::fs::read_dir(target)
                    .map_err(io_err(target))?
                    .filter_map(|e| e.ok())
                    .map(|e| e.file_name().to_string_lossy().into_owned())
                    .filter(|n| !keep.contains(&n.as_str()))
                    .collect();
                if !foreign.is_empty() {
                    return Err(out_err(
                        target,
                        format!(
                            "exists and is not an output folder of a finished run (it has no {MANIFEST}, and it holds {}); \
                             a finished run replaces the folder as a whole, so choose a new --out or empty this one",
                            cut_list(&foreign)
                        ),
                    ));
                }
            }
        }
        let parent = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent).map_err(io_err(&parent))?;
        remove_dead_staging(&parent, &name);
        let staging = parent.join(format!(".{name}.partial-{}", std::process::id()));
        if staging.exists() {
            std::fs::remove_dir_all(&staging).map_err(io_err(&staging))?;
        }
        std::fs::create_dir(&staging).map_err(io_err(&staging))?;
        register(&staging);
        Ok(Self {
            target: target.to_path_buf(),
            staging,
            keep: keep.iter().map(|s| s.to_string()).collect(),
            done: false,
        })
    }

    /// The folder to write the run's files into (the staging folder).
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// The folder the output will have when finished.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// `p` if it lies outside the output folder; its place in the staging folder if it lies in
    /// it (a file the user named inside `--out`, e.g. a checkpoint, is part of the output).
    pub fn place(&self, p: &Path) -> PathBuf {
        let (t, q) = (absolute(&self.target), absolute(p));
        match q.strip_prefix(&t) {
            Ok(rel) => self.staging.join(rel),
            Err(_) => p.to_path_buf(),
        }
    }

    /// Carries the entry `rel` (a file) of the earlier run's folder over into the new one, by a
    /// hard link (a copy where links are not possible); `false` when there is none.
    pub fn carry_over(&self, rel: &Path) -> Result<bool, IoError> {
        let from = self.target.join(rel);
        if !from.is_file() {
            return Ok(false);
        }
        let to = self.staging.join(rel);
        if let Some(d) = to.parent() {
            std::fs::create_dir_all(d).map_err(io_err(d))?;
        }
        if std::fs::hard_link(&from, &to).is_err() {
            std::fs::copy(&from, &to).map_err(io_err(&to))?;
        }
        Ok(true)
    }

    /// Finishes the folder: moves the kept entries of the earlier folder in, writes the manifest
    /// last, and renames the staging folder to the target (the earlier folder is removed).
    /// Returns the target.
    pub fn finish(mut self, command: &str) -> Result<PathBuf, IoError> {
        let old = self.target.is_dir().then(|| {
            let name = self.target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            self.staging.with_file_name(format!(".{name}.old-{}", std::process::id()))
        });
        if let Some(_old) = &old {
            for k in &self.keep {
                let (from, to) = (self.target.join(k), self.staging.join(k));
                if from.exists() && !to.exists() {
                    std::fs::rename(&from, &to).map_err(io_err(&from))?;
                }
            }
        }
        let mut files = BTreeMap::new();
        list_files(&self.staging, Path::new(""), &mut files).map_err(io_err(&self.staging))?;
        let manifest = Manifest {
            format: MANIFEST_FORMAT.into(),
            comminute_version: env!("CARGO_PKG_VERSION").into(),
            command: command.into(),
            files,
        };
        let text = serde_json::to_string_pretty(&manifest).map_err(|e| out_err(&self.staging, e.to_string()))? + "\n";
        crate::atomic::write_atomic(&self.staging.join(MANIFEST), text.as_bytes())?;
        if let Some(old) = &old {
            if old.exists() {
                std::fs::remove_dir_all(old).map_err(io_err(old))?;
            }
            std::fs::rename(&self.target, old).map_err(io_err(&self.target))?;
        }
        std::fs::rename(&self.staging, &self.target).map_err(io_err(&self.target))?;
        unregister(&self.staging);
        self.done = true;
        if let Some(old) = &old {
            let _ = std::fs::remove_dir_all(old);
        }
        Ok(self.target.clone())
    }
}

impl Drop for OutputDir {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_dir_all(&self.staging);
            unregister(&self.staging);
        }
    }
}

/// Removes the staging and old folders `.NAME.partial-PID` / `.NAME.old-PID` in `parent` left
/// by processes that are no longer running.
fn remove_dead_staging(parent: &Path, name: &str) {
    let Ok(entries) = std::fs::read_dir(parent) else { return };
    for e in entries.filter_map(|e| e.ok()) {
        let n = e.file_name().to_string_lossy().into_owned();
        let pid = [".partial-", ".old-"]
            .iter()
            .find_map(|tag| n.strip_prefix(&format!(".{name}{tag}")))
            .and_then(|p| p.parse::<u32>().ok());
        if let Some(pid) = pid
            && pid != std::process::id()
            && !alive(pid)
        {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// Every file under `dir` (relative to the output folder's root `rel`), the manifest excluded.
fn list_files(dir: &Path, rel: &Path, files: &mut BTreeMap<String, u64>) -> std::io::Result<()> {
    for e in std::fs::read_dir(dir)? {
        let e = e?;
        let (path, r) = (e.path(), rel.join(e.file_name()));
        let meta = std::fs::metadata(&path)?;
        if meta.is_dir() {
            list_files(&path, &r, files)?;
        } else if r != Path::new(MANIFEST) {
            let key = r.components().map(|c| c.as_os_str().to_string_lossy()).collect::<Vec<_>>().join("/");
            files.insert(key, meta.len());
        }
    }
    Ok(())
}

/// Checks that `dir` is a finished output folder: its manifest reads, and every file it lists
/// is there with its size. Returns the manifest.
pub fn verify(dir: &Path) -> Result<Manifest, IoError> {
    let mp = dir.join(MANIFEST);
    let text = std::fs::read_to_string(&mp).map_err(io_err(&mp))?;
    let m: Manifest = serde_json::from_str(&text).map_err(|e| out_err(&mp, format!("not a run manifest: {e}")))?;
    if m.format != MANIFEST_FORMAT {
        return Err(out_err(&mp, format!("format '{}', expected '{MANIFEST_FORMAT}'", m.format)));
    }
    for (f, &size) in &m.files {
        let p = dir.join(f);
        match std::fs::metadata(&p) {
            Ok(meta) if meta.len() == size => {}
            Ok(meta) => return Err(out_err(&p, format!("has {} bytes, the manifest says {size}", meta.len()))),
            Err(_) => return Err(out_err(&p, "listed in the manifest but missing")),
        }
    }
    Ok(m)
}

/// The first few names of a list, for a message.
fn cut_list(names: &[String]) -> String {
    let mut v: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
    v.sort_unstable();
    let shown: Vec<String> = v.iter().take(3).map(|s| format!("'{}'", crate::toml_util::cut(s))).collect();
    if v.len() > 3 { format!("{} and {} more", shown.join(", "), v.len() - 3) } else { shown.join(", ") }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(p: &Path, s: &str) {
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, s).unwrap();
    }

    #[test]
    fn a_finished_folder_replaces_the_earlier_one_as_a_whole() {
        let root = tempfile::tempdir().unwrap();
        let out = root.path().join("res");
        let o = OutputDir::begin(&out, &[], &["cache"]).unwrap();
        assert!(!out.exists(), "nothing under the final name while the run writes");
        write(&o.path().join("a.csv"), "1\n");
        write(&o.path().join("vtk/p_1.vtu"), "x");
        std::fs::create_dir_all(out.join("cache")).unwrap();
        write(&out.join("cache/entry.json"), "{}");
        // The cache lives in the final folder during the run, which is then only the cache.
        let o = {
            let done = o.finish("test").unwrap();
            assert_eq!(done, out);
            OutputDir::begin(&out, &[], &["cache"]).unwrap()
        };
        let m = verify(&out).unwrap();
        assert_eq!(m.files.keys().collect::<Vec<_>>(), ["a.csv", "cache/entry.json", "vtk/p_1.vtu"]);
        // A second run: its own files, the cache kept, the stale snapshot gone.
        write(&o.path().join("b.csv"), "22\n");
        o.finish("test").unwrap();
        let m = verify(&out).unwrap();
        assert_eq!(m.files.keys().collect::<Vec<_>>(), ["b.csv", "cache/entry.json"]);
        assert_eq!(m.files["b.csv"], 3);
        assert!(!out.join("vtk").exists() && !out.join("a.csv").exists());
        // No staging or old folders are left.
        let names: Vec<_> = std::fs::read_dir(root.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names, ["res"]);
    }

    #[test]
    fn a_failed_run_leaves_the_earlier_folder_and_no_staging() {
        let root = tempfile::tempdir().unwrap();
        let out = root.path().join("res");
        let o = OutputDir::begin(&out, &[], &[]).unwrap();
        write(&o.path().join("a.csv"), "1\n");
        o.finish("test").unwrap();
        {
            let o = OutputDir::begin(&out, &[], &[]).unwrap();
            write(&o.path().join("b.csv"), "2\n");
            // Dropped without finish: an error in the run.
        }
        assert_eq!(verify(&out).unwrap().files.keys().collect::<Vec<_>>(), ["a.csv"]);
        assert_eq!(std::fs::read_dir(root.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_folder_of_other_files_and_inputs_inside_are_refused() {
        let root = tempfile::tempdir().unwrap();
        let mine = root.path().join("mine");
        write(&mine.join("notes.txt"), "keep me");
        let e = OutputDir::begin(&mine, &[], &["dem-cache"]).unwrap_err().to_string();
        assert!(e.contains("not an output folder of a finished run") && e.contains("'notes.txt'"), "{e}");
        assert!(mine.join("notes.txt").exists());
        // An empty folder, or one with only the cache, is fine.
        let empty = root.path().join("empty");
        std::fs::create_dir_all(empty.join("dem-cache")).unwrap();
        OutputDir::begin(&empty, &[], &["dem-cache"]).unwrap();
        // Inputs.
        let cfg = root.path().join("run/config.toml");
        write(&cfg, "x");
        let e = OutputDir::begin(&root.path().join("run"), &[&cfg], &[]).unwrap_err().to_string();
        assert!(e.contains("holds an input of the run"), "{e}");
        let e = OutputDir::begin(&root.path().join("run/./config.toml"), &[&cfg], &[]).unwrap_err().to_string();
        assert!(e.contains("is also an input"), "{e}");
        let e = check_not_input(&root.path().join("x/../run/config.toml"), &[&cfg], "checkpoint").unwrap_err();
        assert!(e.to_string().contains("checkpoint is also an input"), "{e}");
        // A file in the way, and `.`.
        let e = OutputDir::begin(&cfg, &[], &[]).unwrap_err().to_string();
        assert!(e.contains("is not a folder"), "{e}");
        assert!(OutputDir::begin(Path::new("."), &[], &[]).is_err());
    }

    #[test]
    fn place_carry_over_and_a_damaged_folder() {
        let root = tempfile::tempdir().unwrap();
        let out = root.path().join("res");
        let o = OutputDir::begin(&out, &[], &[]).unwrap();
        write(&o.path().join("vtk/p_0.vtu"), "zero");
        write(&o.path().join("vtk/p_1.vtu"), "one");
        o.finish("test").unwrap();
        let o = OutputDir::begin(&out, &[], &[]).unwrap();
        assert_eq!(o.place(&out.join("cp.json")), o.path().join("cp.json"));
        assert_eq!(o.place(&root.path().join("cp.json")), root.path().join("cp.json"));
        assert!(o.carry_over(Path::new("vtk/p_0.vtu")).unwrap());
        assert!(!o.carry_over(Path::new("vtk/p_9.vtu")).unwrap());
        o.finish("test").unwrap();
        assert_eq!(verify(&out).unwrap().files.keys().collect::<Vec<_>>(), ["vtk/p_0.vtu"]);
        std::fs::write(out.join("vtk/p_0.vtu"), "changed size").unwrap();
        assert!(verify(&out).unwrap_err().to_string().contains("the manifest says 4"));
        std::fs::remove_file(out.join("vtk/p_0.vtu")).unwrap();
        assert!(verify(&out).unwrap_err().to_string().contains("missing"));
    }

    #[test]
    fn staging_of_a_dead_process_is_removed() {
        let root = tempfile::tempdir().unwrap();
        // Pid 4194304 is above Linux's largest pid (2^22).
        let dead = root.path().join(".res.partial-4194304");
        std::fs::create_dir(&dead).unwrap();
        let o = OutputDir::begin(&root.path().join("res"), &[], &[]).unwrap();
        if Path::new("/proc/self").exists() {
            assert!(!dead.exists());
        }
        drop(o);
    }
}
