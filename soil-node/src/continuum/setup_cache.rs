//! The soil's setup kept between the passages of a study: the factors of the effective and
//! static stiffness and the interface condensation. They depend only on the soil section, the
//! interface springs, the soil step and the track's support points and areas (the voids), so a
//! study computes them once per set of voids instead of once per passage (about 10 s each on
//! the default mesh). `[soil] setup_cache` names the folder; the study sets it to
//! `state/soil-setup` in its output folder and removes it when it completes. One file is kept,
//! the last setup's: about 0.5 GB for the default mesh.

use std::hash::{Hash, Hasher};
use std::path::{Path, PathBuf};

use tttz_numerics::sparse::FactorValues;
use tttz_protocol::Setup;

use super::condensation::CondensationParts;

/// Bumped when what is kept changes.
pub const FORMAT: u32 = 1;

#[derive(serde::Serialize, serde::Deserialize)]
pub struct KeptSetup {
    pub format: u32,
    pub key: u64,
    pub k_eff: FactorValues,
    pub k_static: Option<FactorValues>,
    pub condensation: Option<CondensationParts>,
}

/// What the kept setup depends on: the node's version and its whole setup but the partners'
/// time steps.
pub fn key(setup: &Setup) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    (FORMAT, env!("CARGO_PKG_VERSION"), &setup.model, &setup.section, &setup.interfaces, setup.dt.to_bits()).hash(&mut h);
    for port in &setup.upstream {
        port.name.hash(&mut h);
        port.points.iter().flatten().chain(&port.areas).for_each(|v| v.to_bits().hash(&mut h));
    }
    h.finish()
}

fn file(dir: &Path, key: u64) -> PathBuf {
    dir.join(format!("soil-setup-{key:016x}.bin"))
}

/// The kept setup for `key`, if the folder has it (anything unreadable counts as missing).
pub fn load(dir: &Path, key: u64) -> Option<KeptSetup> {
    let f = std::fs::File::open(file(dir, key)).ok()?;
    let mut reader = std::io::BufReader::with_capacity(1 << 20, f);
    let kept: KeptSetup = bincode::serde::decode_from_std_read(&mut reader, bincode::config::standard()).ok()?;
    (kept.format == FORMAT && kept.key == key).then_some(kept)
}

/// Keep `setup` (written to a temporary name, then renamed), and remove the others.
pub fn store(dir: &Path, setup: &KeptSetup) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    let target = file(dir, setup.key);
    let partial = target.with_extension("partial");
    {
        let f = std::fs::File::create(&partial)?;
        let mut writer = std::io::BufWriter::with_capacity(1 << 20, f);
        bincode::serde::encode_into_std_write(setup, &mut writer, bincode::config::standard()).map_err(std::io::Error::other)?;
        std::io::Write::flush(&mut writer)?;
    }
    std::fs::rename(&partial, &target)?;
    for entry in std::fs::read_dir(dir)?.flatten() {
        let path = entry.path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or_default().to_string();
        if name.starts_with("soil-setup-") && path != target {
            let _ = std::fs::remove_file(&path);
        }
    }
    Ok(())
}
