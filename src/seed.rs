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
