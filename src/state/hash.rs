//! State hash = blake3 of the rkyv archive of the whole state (little-endian, fixed layout).
//!
//! Hashing runs every `output.hash_every` steps, so it reuses one archive buffer per thread
//! (no 4 MB allocation and page faults each time) and hashes with blake3's rayon mode (the
//! digest does not depend on the thread count).

use super::State;
use rkyv::util::AlignedVec;
use std::cell::RefCell;

thread_local! {
    static BUFFER: RefCell<AlignedVec> = RefCell::new(AlignedVec::new());
}

/// Archives the state (the snapshot payload).
pub fn state_bytes(s: &State) -> AlignedVec {
    rkyv::to_bytes::<rkyv::rancor::Error>(s).expect("archiving plain data cannot fail")
}

/// Runs `f` on the archived bytes of the state, archived into a reused buffer.
pub fn with_state_bytes<R>(s: &State, f: impl FnOnce(&[u8]) -> R) -> R {
    BUFFER.with(|b| {
        let mut buf = std::mem::take(&mut *b.borrow_mut());
        buf.clear();
        let buf = rkyv::api::high::to_bytes_in::<_, rkyv::rancor::Error>(s, buf).expect("archiving plain data cannot fail");
        let r = f(&buf);
        *b.borrow_mut() = buf;
        r
    })
}

/// blake3 of bytes (rayon mode for large inputs; same digest as the serial hash).
pub fn digest(bytes: &[u8]) -> blake3::Hash {
    if bytes.len() >= 1 << 20 { blake3::Hasher::new().update_rayon(bytes).finalize() } else { blake3::hash(bytes) }
}

/// Hex blake3 of the archived state.
pub fn state_hash(s: &State) -> String {
    with_state_bytes(s, |b| digest(b).to_hex().to_string())
}

impl State {
    /// The state hash (hex blake3 of the archive): what the manifest stores and `diff`,
    /// `bisect` and `verify` compare.
    pub fn hash(&self) -> String {
        state_hash(self)
    }
}
