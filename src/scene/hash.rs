//! A fast deterministic hasher for the loaders' and the shadow-ray BVH's small keys (vertex
//! positions as bits, index triples, grid cells): takes the key's integers, produces a 64-bit
//! hash. Multiply–rotate per 8-byte word (FxHash's step), then MurmurHash3's finalizer, so the
//! low bits hashbrown's bucket index reads depend on the whole key. Not DoS-resistant: no key here comes from
//! an adversary who sees the table. Only for maps that are never iterated, so no output depends
//! on the hash.

/// The [`std::hash::BuildHasher`] of [`FastHasher`].
#[derive(Clone, Copy, Debug, Default)]
pub struct FastHash;

impl std::hash::BuildHasher for FastHash {
    type Hasher = FastHasher;
    fn build_hasher(&self) -> FastHasher {
        FastHasher(0)
    }
}

/// The state of one [`FastHash`] hash.
#[derive(Clone, Copy, Debug)]
pub struct FastHasher(u64);

impl std::hash::Hasher for FastHasher {
    fn finish(&self) -> u64 {
        // The per-word multiply carries input bits upward only, so the low bits (hashbrown's
        // bucket index) would miss the high half of each word: MurmurHash3's 64-bit finalizer
        // spreads every bit of the state over all of them.
        let mut h = self.0;
        h ^= h >> 33;
        h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
        h ^= h >> 33;
        h = h.wrapping_mul(0xc4ce_b9fe_1a85_ec53);
        h ^ (h >> 33)
    }
    fn write(&mut self, bytes: &[u8]) {
        let mut words = bytes.chunks_exact(8);
        for w in &mut words {
            self.write_u64(u64::from_le_bytes(w.try_into().expect("8 bytes")));
        }
        let rest = words.remainder();
        if !rest.is_empty() {
            let mut w = [0u8; 8];
            w[..rest.len()].copy_from_slice(rest);
            self.write_u64(u64::from_le_bytes(w) ^ (rest.len() as u64) << 59);
        }
    }
    fn write_u32(&mut self, v: u32) {
        self.write_u64(v as u64);
    }
    fn write_i64(&mut self, v: i64) {
        self.write_u64(v as u64);
    }
    fn write_usize(&mut self, v: usize) {
        self.write_u64(v as u64);
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::hash::BuildHasher;

    /// Keys that differ in one 32-bit word of three (the case a plain multiply–rotate spreads
    /// badly over the low bits) land in nearly as many of 2^16 buckets as an ideal hash would.
    #[test]
    fn keys_differing_in_one_word_spread_over_the_buckets() {
        for word in 0..3 {
            let mut used = vec![false; 1 << 16];
            let n = 1 << 16;
            for i in 0..n as u32 {
                let mut key = [0x3f80_0000u32, 0x4000_0000, 0x4040_0000];
                key[word] = key[word].wrapping_add(i.wrapping_mul(0x9e37));
                used[(FastHash.hash_one(key) & 0xffff) as usize] = true;
            }
            // An ideal hash of n keys into n buckets fills 1 − 1/e ≈ 63% of them.
            let filled = used.iter().filter(|&&u| u).count() as f64 / n as f64;
            assert!(filled > 0.6, "word {word}: {filled:.3} of the buckets used");
        }
    }
}
