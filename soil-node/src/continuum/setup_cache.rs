//! The soil's setup kept between the passages of a study: the factors of the effective and
//! static stiffness and the interface condensation. They depend only on the soil section, the
//! interface springs, the soil step and the track's support points and areas. They are those of
//! the base system, whose voids are supported ([`super::base_areas`]; the voids are a low-rank
//! correction, [`tttz_numerics::sparse::spring_removal`]), so a study computes them once instead of
//! once per passage or per set of voids (about 10 s each on the default mesh). `[soil] setup_cache` names the folder; the study sets it to
//! `state/soil-setup` in its output folder and removes it when it completes. One file is kept,
//! the last setup's: about 0.5 GB for the default mesh.

use std::hash::{Hash, Hasher};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use tttz_numerics::sparse::spill::{bytes_of, read_raw};
use tttz_numerics::sparse::{FactorValues, FactorValuesRef, KeptFactorRefs, KeptFactors};
use tttz_protocol::Setup;

use super::condensation::CondensationParts;

/// Bumped when what is kept changes.
pub const FORMAT: u32 = 3;

/// What is kept: the factors, and the condensation's parts (its `Z_E` travels apart, raw).
pub struct KeptSetup {
    pub key: u64,
    pub factors: KeptFactors,
    pub condensation: Option<CondensationParts>,
}

/// The file: a bincode header with the small parts and the arrays' lengths, then the large
/// arrays as raw little-endian numbers (bincode decodes them at about 0.5 GB/s; raw reads are
/// bound by the page cache).
/// `P`: the condensation's parts, owned when read, borrowed when written.
#[derive(serde::Serialize, serde::Deserialize)]
struct Header<P> {
    format: u32,
    key: u64,
    k_eff_single: bool,
    k_eff_len: usize,
    k_eff_order: Option<Vec<usize>>,
    k_static: Option<(usize, Option<Vec<usize>>)>,
    condensation: Option<(P, usize)>,
}

/// What the kept setup depends on: the node's version and its whole setup but the partners'
/// time steps.
/// The ports' areas count as the base system's (voids supported, [`super::base_areas`]), so
/// that all voids of a study share one kept setup.
pub fn key(setup: &Setup) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    (FORMAT, env!("CARGO_PKG_VERSION"), &setup.model, &setup.section, &setup.interfaces, setup.dt.to_bits()).hash(&mut h);
    for port in &setup.upstream {
        port.name.hash(&mut h);
        port.points.iter().flatten().chain(&super::base_areas(port)).for_each(|v| v.to_bits().hash(&mut h));
    }
    h.finish()
}

fn file(dir: &Path, key: u64) -> PathBuf {
    dir.join(format!("soil-setup-{key:016x}.bin"))
}

fn read_values(r: &mut impl Read, single: bool, len: usize) -> std::io::Result<FactorValues> {
    Ok(if single { FactorValues::Single(read_raw(r, len)?) } else { FactorValues::Double(read_raw(r, len)?) })
}

fn write_values(w: &mut impl Write, v: FactorValuesRef) -> std::io::Result<()> {
    match v {
        FactorValuesRef::Single(v) => w.write_all(bytes_of(v)),
        FactorValuesRef::Double(v) => w.write_all(bytes_of(v)),
    }
}

/// The kept setup for `key`, if the folder has it (anything unreadable counts as missing).
pub fn load(dir: &Path, key: u64) -> Option<KeptSetup> {
    let f = std::fs::File::open(file(dir, key)).ok()?;
    let mut r = std::io::BufReader::with_capacity(1 << 20, f);
    let header: Header<CondensationParts> = bincode::serde::decode_from_std_read(&mut r, bincode::config::standard()).ok()?;
    if header.format != FORMAT || header.key != key {
        return None;
    }
    let k_eff = read_values(&mut r, header.k_eff_single, header.k_eff_len).ok()?;
    let k_static = match header.k_static {
        Some((len, order)) => Some((read_values(&mut r, false, len).ok()?, order)),
        None => None,
    };
    let condensation = match header.condensation {
        Some((mut parts, z_len)) => {
            parts.z = read_raw(&mut r, z_len).ok()?;
            Some(parts)
        }
        None => None,
    };
    Some(KeptSetup { key, factors: KeptFactors { k_eff, k_eff_order: header.k_eff_order, k_static }, condensation })
}

/// Keep the factors `k` and the condensation's `parts` for `key` (written to a temporary
/// name, then renamed), and remove the other kept setups.
pub fn store(dir: &Path, key: u64, k: &KeptFactorRefs, parts: Option<&CondensationParts>) -> std::io::Result<()> {
    if let Some((FactorValuesRef::Single(_), _)) = &k.k_static {
        return Err(std::io::Error::other("the static factor is kept in f64"));
    }
    // The header carries the parts without `Z_E` (not serialised), which follows raw.
    let condensation = parts.map(|p| (p, p.z.len()));
    let header = Header {
        format: FORMAT,
        key,
        k_eff_single: matches!(k.k_eff, FactorValuesRef::Single(_)),
        k_eff_len: k.k_eff.len(),
        k_eff_order: k.k_eff_order.clone(),
        k_static: k.k_static.as_ref().map(|(v, order)| (v.len(), order.clone())),
        condensation,
    };
    write_file(dir, &header, k, parts.map_or(&[][..], |p| &p.z))
}

fn write_file(dir: &Path, header: &Header<&CondensationParts>, k: &KeptFactorRefs, z: &[f32]) -> std::io::Result<()> {
    let key = header.key;
    std::fs::create_dir_all(dir)?;
    let target = file(dir, key);
    let partial = target.with_extension("partial");
    {
        let f = std::fs::File::create(&partial)?;
        let mut w = std::io::BufWriter::with_capacity(1 << 20, f);
        bincode::serde::encode_into_std_write(header, &mut w, bincode::config::standard()).map_err(std::io::Error::other)?;
        write_values(&mut w, k.k_eff)?;
        if let Some((v, _)) = &k.k_static {
            write_values(&mut w, *v)?;
        }
        w.write_all(bytes_of(z))?;
        w.flush()?;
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
