//! Snapshot files: a 120-byte header, then the rkyv archive of the state.
//!
//! Header (little-endian), format version 2: magic `MESOFRAC` (8 bytes), format version (u32),
//! state layout version (u32), blake3 of the scene text (32 bytes), blake3 of the payload = the
//! state hash (32 bytes), payload length (u64), blake3 of the 88 header bytes before it (32
//! bytes). The last field covers the header (scene hash, versions, length) and, through the
//! state hash, the payload: a flipped bit anywhere in the file is refused. The state hash is
//! the blake3 of the payload alone, as the manifests store it, so the format change from
//! version 1 left every state hash as it was.
//!
//! Version 1 files (88-byte header, no header check; written by earlier builds) are still
//! read: their payload is checked, their header cannot be.
//!
//! Loading checks all of it and validates the archive (bytecheck) before deserialising: a
//! truncated, corrupted, wrong-version or tampered file is refused with a message, never a
//! panic.

use crate::error::{Error, Result};
use crate::state::{ArchivedState, LAYOUT_VERSION, State};
use rkyv::util::AlignedVec;
use std::io::Write;
use std::path::{Path, PathBuf};

pub const MAGIC: &[u8; 8] = b"MESOFRAC";
pub const FORMAT_VERSION: u32 = 2;
/// Header length of the current format [bytes].
pub const HEADER_LEN: usize = 120;
/// Header bytes covered by the header check (and the whole header of version 1).
const HEADER_V1_LEN: usize = 88;

/// Snapshot header fields.
#[derive(Clone, Debug, PartialEq)]
pub struct Header {
    pub format: u32,
    pub layout: u32,
    pub scene_hash: [u8; 32],
    pub state_hash: [u8; 32],
}

/// Serialises a state with its header.
pub fn encode(state: &State, scene_hash: &[u8; 32]) -> Vec<u8> {
    super::hash::with_state_bytes(state, |payload| {
        let mut out = header(payload, &super::hash::digest(payload), scene_hash).to_vec();
        out.extend_from_slice(payload);
        out
    })
}

/// The header of a snapshot of `payload`, whose blake3 is `state_hash`.
fn header(payload: &[u8], state_hash: &blake3::Hash, scene_hash: &[u8; 32]) -> [u8; HEADER_LEN] {
    let mut out = [0u8; HEADER_LEN];
    out[..8].copy_from_slice(MAGIC);
    out[8..12].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
    out[12..16].copy_from_slice(&LAYOUT_VERSION.to_le_bytes());
    out[16..48].copy_from_slice(scene_hash);
    out[48..80].copy_from_slice(state_hash.as_bytes());
    out[80..88].copy_from_slice(&(payload.len() as u64).to_le_bytes());
    let check = blake3::hash(&out[..HEADER_V1_LEN]);
    out[HEADER_V1_LEN..].copy_from_slice(check.as_bytes());
    out
}

/// Writes a snapshot atomically; returns the state hash (hex).
pub fn write(path: &Path, state: &State, scene_hash: &[u8; 32]) -> Result<String> {
    super::hash::with_state_bytes(state, |payload| {
        let h = super::hash::digest(payload);
        write_payload(path, payload, &h, scene_hash)?;
        Ok(h.to_hex().to_string())
    })
}

/// Writes a snapshot of an archived state (`payload`, whose blake3 is `state_hash`)
/// atomically, header and payload straight to the file (no copy of the archive).
fn write_payload(path: &Path, payload: &[u8], state_hash: &blake3::Hash, scene_hash: &[u8; 32]) -> Result<()> {
    let head = header(payload, state_hash, scene_hash);
    crate::files::write_atomic(path, |w| {
        w.write_all(&head)?;
        w.write_all(payload)
    })
    .map_err(|e| Error::io(path, e))
}

/// A snapshot and the records written just before it, in the order they must reach the disk.
pub struct SnapshotBatch {
    /// Small files written atomically first, in this order (manifest, curve, ...).
    pub records: Vec<(PathBuf, Vec<u8>)>,
    /// The snapshot file.
    pub path: PathBuf,
}

/// Writes snapshot batches behind the run, on one background thread: the job archives and
/// hashes the state (the hash enters the manifest at once), hands the bytes over, and steps on
/// while the files are written, synced and renamed. One batch is in flight at a time; the
/// next [`WriteBehind::submit`], [`WriteBehind::wait`] or drop waits for it, so the files
/// reach the disk in the order they were submitted and a kill at any moment still leaves
/// records that cover every step up to the last complete snapshot. A write error surfaces at
/// the next call. The archive buffer travels with the batch and comes back for reuse.
#[derive(Default)]
pub struct WriteBehind {
    pending: Option<std::thread::JoinHandle<(Result<()>, AlignedVec)>>,
    buffer: AlignedVec,
}

impl WriteBehind {
    /// Waits for the batch in flight; its first error, naming the file.
    pub fn wait(&mut self) -> Result<()> {
        let Some(h) = self.pending.take() else { return Ok(()) };
        let (r, buffer) = h.join().expect("the snapshot writer does not panic");
        self.buffer = buffer;
        r
    }

    /// Canonical state -> archive (in the reused buffer) -> blake3, then `before(hash)` (which
    /// records the hash and returns the batch's records and snapshot path), then the batch is
    /// written in the background. Returns the state hash.
    pub fn submit(&mut self, state: &State, scene_hash: &[u8; 32], before: impl FnOnce(&blake3::Hash) -> SnapshotBatch) -> Result<blake3::Hash> {
        self.wait()?;
        let payload = super::hash::archive_into(state, std::mem::take(&mut self.buffer));
        let h = super::hash::digest(&payload);
        let batch = before(&h);
        let scene_hash = *scene_hash;
        self.pending = Some(std::thread::spawn(move || {
            let written = batch.records.iter().try_for_each(|(path, bytes)| crate::files::atomic_write(path, bytes));
            let r = written.and_then(|()| write_payload(&batch.path, &payload, &h, &scene_hash));
            (r, payload)
        }));
        Ok(h)
    }
}

impl Drop for WriteBehind {
    fn drop(&mut self) {
        let _ = self.wait();
    }
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// The header at the start of `bytes`, checked (magic, format version, length and, for
/// format 2, the header check, which covers the state hash), and its length in bytes; `bad`
/// makes the error of a message. The payload and the state layout are not looked at.
fn header_of(bytes: &[u8], bad: &dyn Fn(&str) -> Error) -> Result<(Header, usize)> {
    if bytes.len() < 16 {
        return Err(bad(&format!("truncated: {} bytes, not even a header", bytes.len())));
    }
    if &bytes[0..8] != MAGIC {
        return Err(bad("not a mesofrac snapshot (bad magic)"));
    }
    let u32_at = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap());
    let (format, layout) = (u32_at(8), u32_at(12));
    let header_len = match format {
        1 => HEADER_V1_LEN,
        FORMAT_VERSION => HEADER_LEN,
        _ => return Err(bad(&format!("format version {format}; this build reads versions 1 and {FORMAT_VERSION}"))),
    };
    if bytes.len() < header_len {
        return Err(bad(&format!("truncated: {} bytes, a header alone is {header_len}", bytes.len())));
    }
    if format == FORMAT_VERSION && blake3::hash(&bytes[..HEADER_V1_LEN]).as_bytes() != &bytes[HEADER_V1_LEN..HEADER_LEN] {
        return Err(bad("the header does not match its check (corrupted or tampered header)"));
    }
    let mut scene_hash = [0u8; 32];
    scene_hash.copy_from_slice(&bytes[16..48]);
    let mut state_hash = [0u8; 32];
    state_hash.copy_from_slice(&bytes[48..80]);
    Ok((Header { format, layout, scene_hash, state_hash }, header_len))
}

/// Parses and checks a snapshot; `origin` names it in messages.
pub fn decode(bytes: &[u8], origin: &str) -> Result<(Header, State)> {
    let bad = |m: &str| Error::input(format!("snapshot {origin}: {m}"));
    let (header, header_len) = header_of(bytes, &bad)?;
    let layout = header.layout;
    if layout != LAYOUT_VERSION {
        return Err(bad(&format!("state layout version {layout}; this build reads layout {LAYOUT_VERSION}")));
    }
    let len = u64::from_le_bytes(bytes[80..88].try_into().unwrap());
    let payload = &bytes[header_len..];
    if payload.len() as u64 != len {
        return Err(bad(&format!("truncated or padded: payload is {} bytes, header says {len}", payload.len())));
    }
    if super::hash::digest(payload).as_bytes() != &header.state_hash {
        return Err(bad("payload does not match its stored hash (corrupted or tampered)"));
    }
    let mut aligned = AlignedVec::<16>::with_capacity(payload.len());
    aligned.extend_from_slice(payload);
    let archived = rkyv::access::<ArchivedState, rkyv::rancor::BoxedError>(&aligned).map_err(|e| bad(&format!("invalid archive: {e}")))?;
    let state: State = rkyv::deserialize::<State, rkyv::rancor::BoxedError>(archived).map_err(|e| bad(&format!("cannot deserialise: {e}")))?;
    state.validate().map_err(|e| bad(&format!("inconsistent state: {e}")))?;
    Ok((header, state))
}

/// Reads and checks only the header of a snapshot file ([`header_of`]); the payload is neither
/// read nor checked. A cheap look at the state hash a snapshot claims (`--resume` compares it
/// with the manifest).
pub fn read_header(path: &Path) -> Result<Header> {
    use std::io::Read;
    let bad = |m: &str| Error::input(format!("snapshot {}: {m}", path.display()));
    crate::files::check_regular(path).map_err(|e| bad(&e.to_string()))?;
    let mut bytes = Vec::with_capacity(HEADER_LEN);
    std::fs::File::open(path).and_then(|f| f.take(HEADER_LEN as u64).read_to_end(&mut bytes)).map_err(|e| bad(&e.to_string()))?;
    Ok(header_of(&bytes, &bad)?.0)
}

/// Reads a snapshot file.
pub fn read(path: &Path) -> Result<(Header, State)> {
    let bytes = crate::files::read(path).map_err(|e| Error::input(format!("snapshot {}: {e}", path.display())))?;
    decode(&bytes, &path.display().to_string())
}

/// Hex of a header's state hash.
pub fn hash_hex(h: &Header) -> String {
    hex(&h.state_hash)
}
