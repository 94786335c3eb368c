//! Checkpoints: the full simulation state as named arrays, named `f64` scalars, named `u64`
//! counters and named byte blobs (scene text, RNG state, …), stored in one HDF5 file that is
//! replaced atomically (see [`super::atomic`]): a crash at any point leaves either the previous
//! checkpoint or the new one, complete. Values are stored in their own type (f64 as IEEE f64),
//! so reading gives back the same bits.

use std::collections::BTreeMap;
use std::path::Path;

use super::atomic::write_h5_atomic;
use super::error::{h5err, OutputError, Result};
use super::frame::{check_name, Array};
use super::h5io::{
    read_array, read_attr, read_scalar_dataset, write_array, write_attr, write_scalar_dataset,
    write_str_attr,
};
use super::reader::{check_format, open_h5};

/// Value of the root attribute `format` of a checkpoint file.
pub const CHECKPOINT_FORMAT: &str = "porefrac-checkpoint";
/// Version of the checkpoint layout; a file with another version is refused with
/// [`OutputError::Version`].
pub const CHECKPOINT_FORMAT_VERSION: u32 = 1;

/// Everything needed to continue a run bit-for-bit.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Checkpoint {
    /// Mechanical step counter at the checkpoint.
    pub step: u64,
    /// Simulated time (s).
    pub time_s: f64,
    /// State arrays by name (e.g. `grains.x`, `bonds.pairs`), any row counts.
    pub arrays: BTreeMap<String, Array>,
    /// Real-valued state by name (e.g. `wall.top.y` in m).
    pub scalars: BTreeMap<String, f64>,
    /// Integer state by name (e.g. `remeshes`).
    pub counters: BTreeMap<String, u64>,
    /// Opaque bytes by name (e.g. `scene` TOML text, `rng` state).
    pub blobs: BTreeMap<String, Vec<u8>>,
}

impl Checkpoint {
    /// An empty checkpoint at `step`, `time_s`.
    pub fn new(step: u64, time_s: f64) -> Self {
        Self {
            step,
            time_s,
            ..Self::default()
        }
    }

    fn check_names(&self) -> Result<()> {
        for n in self.arrays.keys() {
            check_name("checkpoint array", n)?;
        }
        for n in self.scalars.keys() {
            check_name("checkpoint scalar", n)?;
        }
        for n in self.counters.keys() {
            check_name("checkpoint counter", n)?;
        }
        for n in self.blobs.keys() {
            check_name("checkpoint blob", n)?;
        }
        Ok(())
    }
}

/// Writes `ckpt` to `path` atomically: into `path.tmp` (replacing any stale one left by a
/// crash), fsync, rename over `path`, fsync the directory.
pub fn write_checkpoint(path: &Path, ckpt: &Checkpoint) -> Result<()> {
    ckpt.check_names()?;
    write_h5_atomic(path, |tmp, file| write_h5(tmp, file, ckpt))
}

fn write_h5(tmp: &Path, file: &hdf5::File, c: &Checkpoint) -> Result<()> {
    write_str_attr(tmp, file, "format", CHECKPOINT_FORMAT)?;
    write_attr(tmp, file, "format_version", &CHECKPOINT_FORMAT_VERSION)?;
    write_str_attr(tmp, file, "porefrac_version", crate::VERSION)?;
    write_attr(tmp, file, "step", &c.step)?;
    write_attr(tmp, file, "time_s", &c.time_s)?;
    let group = |n: &str| file.create_group(n).map_err(h5err(tmp, format!("/{n}")));
    let arrays = group("arrays")?;
    for (n, a) in &c.arrays {
        write_array(tmp, &arrays, n, a)?;
    }
    let scalars = group("scalars")?;
    // Scalar datasets rather than attributes: no object-header size limit on their number.
    for (n, v) in &c.scalars {
        write_scalar_dataset(tmp, &scalars, n, v)?;
    }
    let counters = group("counters")?;
    for (n, v) in &c.counters {
        write_scalar_dataset(tmp, &counters, n, v)?;
    }
    let blobs = group("blobs")?;
    for (n, b) in &c.blobs {
        write_array(tmp, &blobs, n, &Array::from_vec(b.clone()))?;
    }
    Ok(())
}

/// Reads a checkpoint back; a file of another format version gives [`OutputError::Version`]
/// naming both versions.
pub fn read_checkpoint(path: &Path) -> Result<Checkpoint> {
    let file = open_h5(path, false)?;
    check_format(
        path,
        &file,
        "checkpoint",
        CHECKPOINT_FORMAT,
        CHECKPOINT_FORMAT_VERSION,
    )?;
    let mut c = Checkpoint::new(
        read_attr(path, &file, "step")?,
        read_attr(path, &file, "time_s")?,
    );
    let group = |n: &str| file.group(n).map_err(h5err(path, format!("/{n}")));
    let arrays = group("arrays")?;
    for n in arrays.member_names().map_err(h5err(path, "/arrays"))? {
        let a = read_array(path, &arrays, &n)?;
        c.arrays.insert(n, a);
    }
    let scalars = group("scalars")?;
    for n in scalars.member_names().map_err(h5err(path, "/scalars"))? {
        let v = read_scalar_dataset(path, &scalars, &n)?;
        c.scalars.insert(n, v);
    }
    let counters = group("counters")?;
    for n in counters.member_names().map_err(h5err(path, "/counters"))? {
        let v = read_scalar_dataset(path, &counters, &n)?;
        c.counters.insert(n, v);
    }
    let blobs = group("blobs")?;
    for n in blobs.member_names().map_err(h5err(path, "/blobs"))? {
        let a = read_array(path, &blobs, &n)?;
        let bytes = a
            .values::<u8>()
            .map(<[u8]>::to_vec)
            .ok_or_else(|| OutputError::Format {
                path: path.to_path_buf(),
                kind: "checkpoint",
                reason: format!("blob {n:?} is {}, expected u8", a.dtype().name()),
            })?;
        c.blobs.insert(n, bytes);
    }
    Ok(c)
}
