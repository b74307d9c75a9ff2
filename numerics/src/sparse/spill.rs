//! A factor's values on disk while another factor needs the memory.
//!
//! The paper-size soil holds two whole f32 factors of 8.5 GB each (the step and the static
//! stiffness); both at once would take 22 GB of the machine's 23. The static one is needed by
//! the static starts and the rests, the step one by the steps, never both at once, so the one
//! not in use waits in a temporary file ([`super::SparseNewmark::set_one_factor_resident`]).
//! The file is unlinked as soon as it is created: its space is freed when the file handle is
//! dropped, also when the process dies.
//!
//! Also the raw form of the setup caches' large arrays ([`Plain`], [`bytes_of`], [`read_raw`]).

use std::fs::File;
use std::io::{Read, Seek, SeekFrom, Write};

/// Numbers whose every bit pattern is valid and which have no padding: their memory is their
/// file form on a little-endian machine.
pub trait Plain: Copy + Default {}
impl Plain for f32 {}
impl Plain for f64 {}

#[cfg(not(target_endian = "little"))]
compile_error!("factors and setup caches are written in the machine's (little-endian) order");

/// The bytes of `v`, to write.
pub fn bytes_of<T: Plain>(v: &[T]) -> &[u8] {
    // SAFETY: `T` is f32 or f64 (no padding, no invalid values); the slice covers exactly the
    // vector's initialised elements.
    unsafe { std::slice::from_raw_parts(v.as_ptr() as *const u8, std::mem::size_of_val(v)) }
}

/// `len` numbers read from `r` as written by [`bytes_of`].
pub fn read_raw<T: Plain>(r: &mut impl Read, len: usize) -> std::io::Result<Vec<T>> {
    let mut v = vec![T::default(); len];
    // SAFETY: as in `bytes_of`; any bytes read form valid f32 / f64 values.
    let bytes = unsafe { std::slice::from_raw_parts_mut(v.as_mut_ptr() as *mut u8, std::mem::size_of_val(&v[..])) };
    r.read_exact(bytes)?;
    Ok(v)
}

/// f32 values moved to an unlinked temporary file.
#[derive(Debug)]
pub struct Spilled {
    file: File,
    len: usize,
}

impl Spilled {
    /// Write `values` to a new temporary file (in `std::env::temp_dir()`), unlinked at once.
    pub fn write(values: &[f32]) -> std::io::Result<Spilled> {
        let stamp = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
        let path = std::env::temp_dir().join(format!("tttz-factor-{}-{stamp}.f32", std::process::id()));
        let mut file = std::fs::OpenOptions::new().read(true).write(true).create_new(true).open(&path)?;
        std::fs::remove_file(&path)?;
        // In chunks: one write of 8.5 GB is split by the kernel anyway, and a failure (a full
        // disk) comes back sooner.
        for chunk in values.chunks(1 << 26) {
            file.write_all(bytes_of(chunk))?;
        }
        file.flush()?;
        Ok(Spilled { file, len: values.len() })
    }

    /// Numbers held.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Read the values back; the file's space is freed.
    pub fn read(mut self) -> std::io::Result<Vec<f32>> {
        self.file.seek(SeekFrom::Start(0))?;
        read_raw(&mut self.file, self.len)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spilled_values_come_back_to_the_bit() {
        let values: Vec<f32> = (0..100_003).map(|i| (i as f32).sin() * 1e-3 + f32::EPSILON * i as f32).collect();
        let spilled = Spilled::write(&values).unwrap();
        assert_eq!(spilled.len(), values.len());
        let back = spilled.read().unwrap();
        assert!(back.iter().zip(&values).all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}
