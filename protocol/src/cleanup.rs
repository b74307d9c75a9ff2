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

use std::path::Path;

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
