//! State hash = blake3 of the rkyv archive of the whole state (little-endian, fixed layout).
//!
//! Hashing runs every `output.hash_every` steps, so it never materialises the archive: the
//! serialiser streams its bytes through a small staging buffer straight into blake3
//! ([`HashWriter`]), which reads each byte while it is still in cache. The digest is that of
//! the same byte sequence as the snapshot payload ([`with_state_bytes`]); a test checks it.
//! Snapshots reuse one archive buffer per thread (no 4 MB allocation and page faults each time).

use super::State;
use rkyv::ser::{Positional, Writer};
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
        let buf = archive_into(s, std::mem::take(&mut *b.borrow_mut()));
        let r = f(&buf);
        *b.borrow_mut() = buf;
        r
    })
}

/// Archives the state into `buf` (cleared first; its capacity is reused).
pub fn archive_into(s: &State, mut buf: AlignedVec) -> AlignedVec {
    buf.clear();
    rkyv::api::high::to_bytes_in::<_, rkyv::rancor::Error>(s, buf).expect("archiving plain data cannot fail")
}

/// blake3 of bytes (rayon mode for large inputs; same digest as the serial hash).
pub fn digest(bytes: &[u8]) -> blake3::Hash {
    if bytes.len() >= 1 << 20 { blake3::Hasher::new().update_rayon(bytes).finalize() } else { blake3::hash(bytes) }
}

/// Staging size of [`HashWriter`] [bytes]: small enough to stay in L1/L2, large enough for
/// blake3's SIMD to hash many 1 KiB chunks per call.
const STAGE: usize = 1 << 16;

/// Pieces from this size on are hashed in blake3's rayon mode (below it blake3 advises the
/// serial mode) [bytes].
const RAYON_MIN: usize = 1 << 17;

/// An rkyv writer that feeds the archive to blake3 as it is produced. rkyv's serialiser only
/// appends (padding included), so the hashed bytes are exactly the archive's. Pieces of
/// `RAYON_MIN` bytes or more (the large arrays) go to blake3's rayon mode: the digest is the same
/// (blake3 is a tree hash), and on two threads the reference run's hash steps took 13 % less
/// (`hash_snapshot` 0.295 to 0.257 s; one thread unchanged).
struct HashWriter {
    hasher: blake3::Hasher,
    stage: Vec<u8>,
    pos: usize,
}

impl HashWriter {
    fn new() -> Self {
        HashWriter { hasher: blake3::Hasher::new(), stage: Vec::with_capacity(STAGE), pos: 0 }
    }

    fn finalize(mut self) -> blake3::Hash {
        self.hasher.update(&self.stage);
        self.hasher.finalize()
    }
}

impl Positional for HashWriter {
    fn pos(&self) -> usize {
        self.pos
    }
}

impl<E> Writer<E> for HashWriter {
    fn write(&mut self, bytes: &[u8]) -> Result<(), E> {
        self.pos += bytes.len();
        if self.stage.len() + bytes.len() > STAGE {
            self.hasher.update(&self.stage);
            self.stage.clear();
        }
        if bytes.len() >= RAYON_MIN {
            self.hasher.update_rayon(bytes);
        } else if bytes.len() >= STAGE {
            self.hasher.update(bytes);
        } else {
            self.stage.extend_from_slice(bytes);
        }
        Ok(())
    }
}

/// blake3 of the archived state, streamed (the digest of [`with_state_bytes`]'s bytes).
pub fn state_digest(s: &State) -> blake3::Hash {
    let w = rkyv::api::high::to_bytes_in::<_, rkyv::rancor::Error>(s, HashWriter::new()).expect("archiving plain data cannot fail");
    w.finalize()
}

/// Hex blake3 of the archived state.
pub fn state_hash(s: &State) -> String {
    state_digest(s).to_hex().to_string()
}

impl State {
    /// The state hash (hex blake3 of the archive): what the manifest stores and `diff`,
    /// `bisect` and `verify` compare.
    pub fn hash(&self) -> String {
        state_hash(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The streamed digest is the blake3 of the archive bytes, for archives smaller and larger
    /// than the staging buffer and with odd-sized pieces between the large arrays.
    #[test]
    fn streamed_hash_is_the_hash_of_the_archive() {
        let mut s = State::default();
        assert_eq!(state_digest(&s), with_state_bytes(&s, blake3::hash));
        s.particles.x = (0..20_000).map(|k| k as f64 * 0.37).collect();
        s.particles.y = (0..3).map(|k| -(k as f64)).collect();
        s.broken_bonds.i = vec![7, 8, 9];
        s.broken_bonds.step = (0..9_000).collect();
        s.thickness = 0.375e-3;
        let streamed = state_digest(&s);
        assert_eq!(streamed, with_state_bytes(&s, blake3::hash));
        assert_eq!(streamed, with_state_bytes(&s, digest));
        s.particles.x[12_345] += 1e-12;
        assert_ne!(state_digest(&s), streamed);
    }
}
