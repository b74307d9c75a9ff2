//! A study's static starts, each from the one before (issue 19, `[study] reuse_static_start`).
//!
//! Every passage of a study starts from the static equilibrium of the coupled system under the
//! train at rest (`run.static_start`). From one passage to the next only the settlement the
//! track rests on and its voids change: the equilibrium moves little, and the interface's
//! response (the track and soil are linear) hardly at all. So a passage's static window starts
//! from the last passage's converged soil interface state, and its IQN-ILS model starts with
//! the secant pairs the static windows learned so far, as if it were the next instant of the
//! same run ([`crate::coupling::Accelerator::seed`]). It converges to the same tolerance:
//! what changes is the number of iterations (cold, the default study's static start takes 41,
//! about 2.3 s of a passage), not the equilibrium beyond the tolerance.
//!
//! A passage reads the file of the last passage simulated before it and writes its own
//! (`state/static-start-KKK.bin`), so a resumed study reads what the uninterrupted one read.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::RunError;
use crate::results::write_atomic;

/// Where a run reads the last passage's static start and keeps its own.
#[derive(Debug, Clone, PartialEq)]
pub struct StaticStartFiles {
    /// The last simulated passage's file (None: the study's first passage starts cold).
    pub from: Option<PathBuf>,
    pub to: PathBuf,
}

/// A converged static start: what the next passage's starts from.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct KeptStaticStart {
    /// The interface it belongs to (the run's Jacobian key and the iterated entries' count):
    /// another interface ignores it.
    key: u64,
    /// The converged soil interface state, its iterated entries (unscaled: m, m/s).
    pub x: Vec<f64>,
    /// Secant pairs `(V, W)` of the static windows (scaled, as the scheme iterates), oldest
    /// first.
    pub pairs: Vec<(Vec<f64>, Vec<f64>)>,
}

impl KeptStaticStart {
    pub fn new(key: u64, x: Vec<f64>, pairs: Vec<(Vec<f64>, Vec<f64>)>) -> Self {
        KeptStaticStart { key, x, pairs }
    }

    /// The kept start at `path` if it belongs to `key` and has `n` iterated entries (None if
    /// there is none, or it is another interface's or unreadable: the start is then cold).
    pub fn load(path: &Path, key: u64, n: usize) -> Option<Self> {
        let bytes = std::fs::read(path).ok()?;
        let (kept, _): (KeptStaticStart, usize) = bincode::serde::decode_from_slice(&bytes, bincode::config::standard()).ok()?;
        let fits = kept.key == key && kept.x.len() == n && kept.pairs.iter().all(|(v, w)| v.len() == n && w.len() == n);
        fits.then_some(kept)
    }

    /// Write it to `path` ([`write_atomic`]: a reader never sees half of it).
    pub fn save(&self, path: &Path) -> Result<(), RunError> {
        let bytes = bincode::serde::encode_to_vec(self, bincode::config::standard()).map_err(|e| RunError::io(path, std::io::Error::other(e)))?;
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| RunError::io(dir, e))?;
        }
        write_atomic(path, &bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_kept_start_comes_back_only_for_its_own_interface() {
        let dir = std::env::temp_dir().join(format!("tttz-warm-start-{}", std::process::id()));
        let path = dir.join("state").join("static-start-001.bin");
        let kept = KeptStaticStart::new(7, vec![1e-3, -2e-4, 5.0], vec![(vec![1.0, 2.0, 3.0], vec![0.5, 0.25, 0.125])]);
        kept.save(&path).unwrap();
        let back = KeptStaticStart::load(&path, 7, 3).expect("its own interface");
        assert_eq!(back.x, kept.x);
        assert_eq!(back.pairs, kept.pairs);
        assert!(KeptStaticStart::load(&path, 8, 3).is_none(), "another interface's key");
        assert!(KeptStaticStart::load(&path, 7, 4).is_none(), "another entry count");
        std::fs::write(&path, b"not a kept start").unwrap();
        assert!(KeptStaticStart::load(&path, 7, 3).is_none(), "unreadable");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
