//! Removal of a run's iceoryx2 files.
//!
//! iceoryx2 removes its files when every process drops its ports cleanly. A node that was
//! killed (SIGKILL, a crash) cannot, so the orchestrator calls [`remove_run_files`] after all
//! its children are reaped: every file whose name starts with the run's prefix goes, wherever
//! iceoryx2 put it, and so does a per-node directory that this leaves empty. Files of other
//! runs have another prefix and are never touched.
//!
//! Should a run's files outlive all its processes anyway (every process of a run, its reaper
//! included, names the run id on its command line), the next run removes them:
//! [`remove_orphaned_runs`].
//!
//! iceoryx2's own directories (`/tmp/iceoryx2`, its `nodes` and `services`) are shared by all
//! runs. Every process that creates an iceoryx2 node holds them ([`hold_shared_dirs`], a shared
//! `flock` on `/tmp/iceoryx2`, from [`crate::link::create_node`]) until it ends; at its end it
//! gives its hold up and removes them if they are empty and nobody else holds them
//! ([`release_and_remove_shared_dirs`], run at exit), so the last process of the last run
//! leaves nothing.

use std::fs::File;
use std::os::unix::fs::MetadataExt;
use std::path::Path;
use std::sync::Mutex;

use crate::RunId;

/// Where iceoryx2 0.10 keeps files on Linux.
pub const SHM_DIR: &str = "/dev/shm";
pub const ROOT_DIR: &str = "/tmp/iceoryx2";

/// Remove every file of `run` under `/dev/shm` and `/tmp/iceoryx2`. Returns how many files
/// were removed. Call only when no process of the run is alive any more.
pub fn remove_run_files(run: &RunId) -> usize {
    let prefix = run.file_prefix();
    remove_in(Path::new(SHM_DIR), &prefix, false) + remove_in(Path::new(ROOT_DIR), &prefix, true)
}

/// Files of `run` that still exist (for tests and the final check of a run).
pub fn leftover_files(run: &RunId) -> Vec<std::path::PathBuf> {
    let prefix = run.file_prefix();
    let mut found = Vec::new();
    collect(Path::new(SHM_DIR), &prefix, false, &mut found);
    collect(Path::new(ROOT_DIR), &prefix, true, &mut found);
    found
}

/// Remove the files of every tttz run that no live process names on its command line and whose
/// newest file is older than `min_age` (a run being set up has its reaper before its first
/// file, but the margin costs nothing). Returns the runs removed.
pub fn remove_orphaned_runs(min_age: std::time::Duration) -> Vec<RunId> {
    let live = live_command_lines();
    let mut newest: std::collections::BTreeMap<String, std::time::SystemTime> = Default::default();
    let mut note = |dir: &Path| {
        let mut found = Vec::new();
        collect(dir, "iox2_tttz_", true, &mut found);
        for path in found {
            let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
            let Some(id) = name.strip_prefix("iox2_tttz_").and_then(|rest| rest.split('_').next()) else { continue };
            let modified = std::fs::metadata(&path).and_then(|m| m.modified()).unwrap_or(std::time::UNIX_EPOCH);
            let entry = newest.entry(id.to_string()).or_insert(modified);
            *entry = (*entry).max(modified);
        }
    };
    note(Path::new(SHM_DIR));
    note(Path::new(ROOT_DIR));
    let now = std::time::SystemTime::now();
    let mut removed = Vec::new();
    for (id, modified) in newest {
        let old = now.duration_since(modified).map(|age| age >= min_age).unwrap_or(false);
        let named = live.iter().any(|args| args.iter().any(|a| a == &id));
        if let (true, false, Ok(run)) = (old, named, RunId::new(id)) {
            remove_run_files(&run);
            removed.push(run);
        }
    }
    removed
}

/// The arguments of every process (Linux `/proc/<pid>/cmdline`).
fn live_command_lines() -> Vec<Vec<String>> {
    let Ok(entries) = std::fs::read_dir("/proc") else { return Vec::new() };
    entries
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().bytes().all(|b| b.is_ascii_digit()))
        .filter_map(|e| std::fs::read(e.path().join("cmdline")).ok())
        .map(|bytes| bytes.split(|&b| b == 0).map(|a| String::from_utf8_lossy(a).into_owned()).collect())
        .collect()
}

/// This process's hold on the shared directories.
static HOLD: Mutex<Option<File>> = Mutex::new(None);

/// Whether `file` is still the directory at `path` (it may have been removed and made anew
/// between opening and locking it).
fn is_current(file: &File, path: &Path) -> bool {
    match (file.metadata(), std::fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.ino() == b.ino() && a.dev() == b.dev(),
        _ => false,
    }
}

/// A shared lock on the directory `root` (made if missing) that is still the one at `root`.
fn hold_at(root: &Path) -> Option<File> {
    for _ in 0..20 {
        std::fs::create_dir_all(root).ok()?;
        let dir = File::open(root).ok()?;
        dir.lock_shared().ok()?;
        if is_current(&dir, root) {
            return Some(dir);
        }
    }
    None
}

/// Remove the empty directories under `root` and `root` itself, if nobody holds it.
fn remove_unheld_at(root: &Path) -> bool {
    let Ok(dir) = File::open(root) else { return false };
    if dir.try_lock().is_err() || !is_current(&dir, root) {
        return false;
    }
    if let Ok(entries) = std::fs::read_dir(root) {
        for entry in entries.flatten() {
            if entry.file_type().map(|t| t.is_dir()).unwrap_or(false) {
                // Fails, and keeps it, unless empty.
                let _ = std::fs::remove_dir(entry.path());
            }
        }
    }
    std::fs::remove_dir(root).is_ok()
}

/// Hold the shared iceoryx2 directories for the rest of this process (idempotent); best
/// effort: a failure only means they may be removed under a later run's nose, which then
/// makes them again.
pub fn hold_shared_dirs() {
    let mut hold = HOLD.lock().unwrap_or_else(|e| e.into_inner());
    if hold.is_none() {
        *hold = hold_at(Path::new(ROOT_DIR));
        static AT_EXIT: std::sync::Once = std::sync::Once::new();
        // Every process that holds releases at its end, however it ends normally (a return
        // from main, `process::exit`), test binaries too.
        // SAFETY: registers a plain function; it only touches this module's state.
        AT_EXIT.call_once(|| unsafe {
            libc::atexit(release_at_exit);
        });
    }
}

extern "C" fn release_at_exit() {
    let _ = std::panic::catch_unwind(release_and_remove_shared_dirs);
}

/// At the end of a process (registered with `atexit` by [`hold_shared_dirs`]; a process that
/// holds nothing, such as the reaper, calls it itself): give its hold up and remove the shared
/// directories if they are empty and no other process holds them. Returns whether they were
/// removed. Never blocks: if another thread is taking the hold just then, it does nothing.
pub fn release_and_remove_shared_dirs() -> bool {
    match HOLD.try_lock() {
        Ok(mut hold) => drop(hold.take()),
        Err(std::sync::TryLockError::Poisoned(e)) => drop(e.into_inner().take()),
        Err(std::sync::TryLockError::WouldBlock) => return false,
    }
    remove_unheld_at(Path::new(ROOT_DIR))
}

fn collect(dir: &Path, prefix: &str, recurse: bool, found: &mut Vec<std::path::PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for entry in entries.flatten() {
        let path = entry.path();
        let is_dir = entry.file_type().map(|t| t.is_dir()).unwrap_or(false);
        if is_dir {
            if recurse {
                collect(&path, prefix, true, found);
            }
        } else if entry.file_name().to_string_lossy().starts_with(prefix) {
            found.push(path);
        }
    }
}

fn remove_in(dir: &Path, prefix: &str, recurse: bool) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else { return 0 };
    let mut removed = 0;
    for entry in entries.flatten() {
        let path = entry.path();
        let is_dir = entry.file_type().map(|t| t.is_dir()).unwrap_or(false);
        if is_dir {
            if recurse {
                let here = remove_in(&path, prefix, true);
                removed += here;
                // A per-node directory (named by node id, below `nodes/`) that held only this
                // run's files is empty now; the shared top-level directories stay.
                if here > 0 && path.parent().map(|p| p != Path::new(ROOT_DIR)).unwrap_or(false) {
                    let _ = std::fs::remove_dir(&path);
                }
            }
        } else if entry.file_name().to_string_lossy().starts_with(prefix)
            && std::fs::remove_file(&path).is_ok()
        {
            removed += 1;
        }
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A held root stays (also when another holder gives up), an empty unheld one goes with its
    /// empty subdirectories, and a subdirectory with a file keeps the root.
    #[test]
    fn shared_dirs_go_only_when_empty_and_unheld() {
        let root = std::env::temp_dir().join(format!("tttz-shared-dirs-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let a = hold_at(&root).unwrap();
        let b = hold_at(&root).unwrap();
        std::fs::create_dir_all(root.join("nodes")).unwrap();
        std::fs::create_dir_all(root.join("services")).unwrap();
        drop(a);
        assert!(!remove_unheld_at(&root), "b still holds it");
        assert!(root.join("nodes").is_dir());
        drop(b);
        // A process another test forks holds a copy of the lock until it execs: try again.
        let retry = |done: &dyn Fn() -> bool| {
            for _ in 0..200 {
                remove_unheld_at(&root);
                if done() {
                    return true;
                }
                std::thread::sleep(std::time::Duration::from_millis(10));
            }
            false
        };
        std::fs::write(root.join("services").join("x"), b"").unwrap();
        assert!(retry(&|| !root.join("nodes").exists()), "unheld: the empty nodes/ goes");
        assert!(root.join("services").join("x").exists() && root.exists(), "a file is left: services/ and the root stay");
        std::fs::remove_file(root.join("services").join("x")).unwrap();
        assert!(retry(&|| !root.exists()));
        // A hold on a root removed and made anew is no hold: hold_at makes and locks the new one.
        let c = hold_at(&root).unwrap();
        assert!(is_current(&c, &root));
        drop(c);
        assert!(retry(&|| !root.exists()));
    }

    /// Files of a run no process names, older than the margin, go; those of a run a live
    /// process names, and fresh ones, stay.
    #[test]
    fn orphaned_runs_are_removed_and_live_ones_kept() {
        let ids = [RunId::fresh(), RunId::fresh(), RunId::fresh()];
        let [orphan, live, fresh] = &ids;
        let hour_ago = std::time::SystemTime::now() - std::time::Duration::from_secs(3600);
        for (run, old) in [(orphan, true), (live, true), (fresh, false)] {
            let path = Path::new(SHM_DIR).join(format!("{}test.data", run.file_prefix()));
            let file = std::fs::File::create(&path).unwrap();
            if old {
                file.set_modified(hour_ago).unwrap();
            }
        }
        let mut owner = std::process::Command::new("sh").args(["-c", "sleep 30", live.as_str()]).spawn().unwrap();
        std::thread::sleep(std::time::Duration::from_millis(100));
        let removed = remove_orphaned_runs(std::time::Duration::from_secs(60));
        let _ = owner.kill();
        let _ = owner.wait();
        let left: Vec<bool> = ids.iter().map(|r| !leftover_files(r).is_empty()).collect();
        for r in &ids {
            remove_run_files(r);
        }
        assert!(removed.contains(orphan), "{removed:?}");
        assert_eq!(left, [false, true, true], "orphan, live, fresh still there");
    }
}
