//! Checkpoints of a whole [`Simulation`]: every piece of state that influences the next step
//! (grains, pair and bond records, walls, neighbour-list and Verlet bookkeeping, pore mesh,
//! network, flow state, solver buffers, fracture tracker, stage counters), serialised with serde
//! into one binary file that is replaced atomically. A run restored from a checkpoint continues
//! bit-for-bit like the uninterrupted run (tests/checkpoint.rs).
//!
//! File layout (all integers little-endian; documented in `docs/output.md`, "Checkpoints"):
//!
//! | bytes | content |
//! |---|---|
//! | 8 | magic `PFRCKPT\n` |
//! | 4 | format version `u32` ([`CHECKPOINT_VERSION`]) |
//! | 2 + n | porefrac version: `u16` length, then UTF-8 |
//! | 8 | payload length `u64` |
//! | 4 | CRC-32 (IEEE) of the payload |
//! | … | payload: postcard encoding of the scene's base directory and the [`Simulation`] |
//!
//! Postcard stores `f64` as its 8 IEEE bytes, so every float reads back with the same bits.
//! It is not self-describing: a file is only readable by the build layout that wrote it, hence
//! the porefrac version check (a changed struct without a version bump is caught by the decoder
//! failing or by trailing bytes, reported as [`HfError::CheckpointCorrupt`]).

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::HfError;
use crate::simulation::Simulation;

/// First eight bytes of every checkpoint file.
pub const CHECKPOINT_MAGIC: [u8; 8] = *b"PFRCKPT\n";

/// Version of the checkpoint file layout (header and payload encoding). Bump it whenever the
/// header changes or a state struct gains, loses or reorders a field.
pub const CHECKPOINT_VERSION: u32 = 9;

/// Bytes of the fixed header before the porefrac version string (magic + format version).
const HEAD: usize = 8 + 4;

/// What is serialised: the simulation and the one scene field serde skips.
#[derive(serde::Serialize)]
struct BodyRef<'a> {
    base_dir: &'a Path,
    sim: &'a Simulation,
}

#[derive(serde::Deserialize)]
struct Body {
    base_dir: PathBuf,
    sim: Simulation,
}

/// The checkpoint file's bytes for `sim` (header and payload); `path` only names the file in
/// errors.
pub fn encode_checkpoint(sim: &Simulation, path: &Path) -> Result<Vec<u8>, HfError> {
    let body = BodyRef {
        base_dir: &sim.scene().base_dir,
        sim,
    };
    let payload = postcard::to_stdvec(&body).map_err(|e| HfError::CheckpointEncode {
        path: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    let version = crate::VERSION.as_bytes();
    let mut out = Vec::with_capacity(HEAD + 2 + version.len() + 12 + payload.len());
    out.extend_from_slice(&CHECKPOINT_MAGIC);
    out.extend_from_slice(&CHECKPOINT_VERSION.to_le_bytes());
    out.extend_from_slice(&(version.len() as u16).to_le_bytes());
    out.extend_from_slice(version);
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    out.extend_from_slice(&payload);
    Ok(out)
}

/// A simulation from checkpoint file bytes; `path` only names the file in errors.
pub fn decode_checkpoint(bytes: &[u8], path: &Path) -> Result<Simulation, HfError> {
    let p = || path.to_path_buf();
    if bytes.len() < CHECKPOINT_MAGIC.len() || bytes[..8] != CHECKPOINT_MAGIC {
        return Err(HfError::NotACheckpoint { path: p() });
    }
    let truncated = |needed: usize| HfError::CheckpointTruncated {
        path: p(),
        expected: needed as u64,
        actual: bytes.len() as u64,
    };
    if bytes.len() < HEAD + 2 {
        return Err(truncated(HEAD + 2));
    }
    let u16_at = |i: usize| u16::from_le_bytes([bytes[i], bytes[i + 1]]);
    let u32_at = |i: usize| u32::from_le_bytes(bytes[i..i + 4].try_into().expect("4 bytes"));
    let u64_at = |i: usize| u64::from_le_bytes(bytes[i..i + 8].try_into().expect("8 bytes"));
    let format = u32_at(8);
    let vlen = u16_at(HEAD) as usize;
    let vstart = HEAD + 2;
    if bytes.len() < vstart + vlen + 12 {
        return Err(truncated(vstart + vlen + 12));
    }
    let written_by = String::from_utf8_lossy(&bytes[vstart..vstart + vlen]).into_owned();
    if format != CHECKPOINT_VERSION || written_by != crate::VERSION {
        return Err(HfError::CheckpointVersion {
            path: p(),
            format,
            written_by,
        });
    }
    let len_at = vstart + vlen;
    let payload_len = u64_at(len_at);
    let crc = u32_at(len_at + 8);
    let start = len_at + 12;
    let have = (bytes.len() - start) as u64;
    if have < payload_len {
        return Err(HfError::CheckpointTruncated {
            path: p(),
            expected: start as u64 + payload_len,
            actual: bytes.len() as u64,
        });
    }
    if have > payload_len {
        return Err(HfError::CheckpointCorrupt {
            path: p(),
            reason: format!(
                "{} bytes after the declared payload of {payload_len} bytes",
                have - payload_len
            ),
        });
    }
    let payload = &bytes[start..];
    let actual_crc = crc32fast::hash(payload);
    if actual_crc != crc {
        return Err(HfError::CheckpointCorrupt {
            path: p(),
            reason: format!("payload CRC-32 is {actual_crc:08x}, the header says {crc:08x}"),
        });
    }
    let (body, rest): (Body, &[u8]) =
        postcard::take_from_bytes(payload).map_err(|e| HfError::CheckpointCorrupt {
            path: p(),
            reason: format!("cannot decode the state: {e}"),
        })?;
    if !rest.is_empty() {
        return Err(HfError::CheckpointCorrupt {
            path: p(),
            reason: format!("{} undecoded bytes after the state", rest.len()),
        });
    }
    let mut sim = body.sim;
    sim.restored(body.base_dir);
    Ok(sim)
}

/// Writes `sim` to `path` atomically: into `path.tmp` in the same directory (replacing a stale
/// one left by a crash), fsync, rename over `path`, fsync the directory. A crash at any instant
/// leaves either the previous checkpoint or the new one, complete.
pub fn write_checkpoint(sim: &Simulation, path: &Path) -> Result<(), HfError> {
    let bytes = encode_checkpoint(sim, path)?;
    let tmp = crate::output::tmp_path(path);
    let res = (|| {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(&bytes)?;
        f.sync_all()
    })();
    if let Err(source) = res {
        // The final name is untouched; do not leave the partial file behind either.
        let _ = fs::remove_file(&tmp);
        return Err(HfError::Write {
            path: tmp.clone(),
            source,
        });
    }
    crate::output::commit(&tmp, path)?;
    Ok(())
}

/// Reads a checkpoint written by [`write_checkpoint`]. Errors name the file and say what is
/// wrong: unreadable, not a checkpoint, another format or porefrac version, truncated, corrupt.
pub fn read_checkpoint(path: &Path) -> Result<Simulation, HfError> {
    let bytes = fs::read(path).map_err(|source| HfError::CheckpointRead {
        path: path.to_path_buf(),
        source,
    })?;
    decode_checkpoint(&bytes, path)
}

impl Simulation {
    /// Writes this simulation's checkpoint to `path` (see [`write_checkpoint`]).
    pub fn checkpoint(&self, path: &Path) -> Result<(), HfError> {
        write_checkpoint(self, path)
    }

    /// The simulation saved in the checkpoint at `path` (see [`read_checkpoint`]).
    pub fn restore(path: &Path) -> Result<Simulation, HfError> {
        read_checkpoint(path)
    }
}
