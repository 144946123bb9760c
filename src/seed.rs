//! Seeded random number streams: every random choice in dbtrain flows from a user `--seed`.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The RNG of stream `stream` under `seed`: independent streams for parallel work items, so that
/// results do not depend on how rayon schedules them.
pub fn rng_for(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// A seed derived from `seed` and a path of indices (e.g. instance, repeat), well mixed
/// (SplitMix64 per step), so that nested work items get unrelated, reproducible seeds.
pub fn derive_seed(seed: u64, path: &[u64]) -> u64 {
    let mut z = seed;
    for &p in path {
        z = z
            .wrapping_add(0x9E37_79B9_7F4A_7C15)
            .wrapping_add(p.wrapping_mul(0xD1B5_4A32_D192_ED03));
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
    }
    z
}

/// A stable 64-bit hash (FNV-1a) of `text`, the same on every machine and build: fingerprints
/// of configs stored in part files, so that a rerun never mixes parts of different configs.
pub fn stable_hash(text: &str) -> u64 {
    stable_hash_bytes(text.as_bytes())
}

/// `stable_hash` of raw bytes (e.g. the digests of checkpoint weight files).
pub fn stable_hash_bytes(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// A resolved config that is stored as TOML and fingerprinted, so that resumable work (dataset
/// parts, bench parts, tune progress) can tell whether it was made with the same config.
pub trait Fingerprint: serde::Serialize + std::fmt::Debug {
    /// The config as TOML (its Debug form if it cannot be written as TOML, so that two
    /// different configs never share a fingerprint).
    fn to_toml(&self) -> String {
        toml::to_string(self).unwrap_or_else(|_| format!("{self:?}"))
    }

    /// A stable fingerprint of `to_toml`.
    fn fingerprint(&self) -> u64 {
        stable_hash(&self.to_toml())
    }
}
