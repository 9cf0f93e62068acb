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
use crate::files::atomic_write;
use crate::state::{ArchivedState, LAYOUT_VERSION, State};
use rkyv::util::AlignedVec;
use std::path::Path;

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
    super::hash::with_state_bytes(state, |payload| encode_payload(payload, scene_hash))
}

fn encode_payload(payload: &[u8], scene_hash: &[u8; 32]) -> Vec<u8> {
    let h = super::hash::digest(payload);
    let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&LAYOUT_VERSION.to_le_bytes());
    out.extend_from_slice(scene_hash);
    out.extend_from_slice(h.as_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    let check = blake3::hash(&out[..HEADER_V1_LEN]);
    out.extend_from_slice(check.as_bytes());
    out.extend_from_slice(payload);
    out
}

/// Writes a snapshot atomically; returns the state hash (hex).
pub fn write(path: &Path, state: &State, scene_hash: &[u8; 32]) -> Result<String> {
    let bytes = encode(state, scene_hash);
    let hash = hex(&bytes[48..80]);
    atomic_write(path, &bytes)?;
    Ok(hash)
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// Parses and checks a snapshot; `origin` names it in messages.
pub fn decode(bytes: &[u8], origin: &str) -> Result<(Header, State)> {
    let bad = |m: &str| Error::input(format!("snapshot {origin}: {m}"));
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
    if layout != LAYOUT_VERSION {
        return Err(bad(&format!("state layout version {layout}; this build reads layout {LAYOUT_VERSION}")));
    }
    let mut scene_hash = [0u8; 32];
    scene_hash.copy_from_slice(&bytes[16..48]);
    let mut state_hash = [0u8; 32];
    state_hash.copy_from_slice(&bytes[48..80]);
    let len = u64::from_le_bytes(bytes[80..88].try_into().unwrap());
    let payload = &bytes[header_len..];
    if payload.len() as u64 != len {
        return Err(bad(&format!("truncated or padded: payload is {} bytes, header says {len}", payload.len())));
    }
    if super::hash::digest(payload).as_bytes() != &state_hash {
        return Err(bad("payload does not match its stored hash (corrupted or tampered)"));
    }
    let mut aligned = AlignedVec::<16>::with_capacity(payload.len());
    aligned.extend_from_slice(payload);
    let archived = rkyv::access::<ArchivedState, rkyv::rancor::BoxedError>(&aligned).map_err(|e| bad(&format!("invalid archive: {e}")))?;
    let state: State = rkyv::deserialize::<State, rkyv::rancor::BoxedError>(archived).map_err(|e| bad(&format!("cannot deserialise: {e}")))?;
    state.validate().map_err(|e| bad(&format!("inconsistent state: {e}")))?;
    Ok((Header { format, layout, scene_hash, state_hash }, state))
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
