//! Seed derivation. Every random stream in `lfo` is a `ChaCha8Rng` seeded from the master seed and
//! the identity of the task that uses it (say `["simulate", "rnd_walk", "maze"]`), so a task draws the
//! same numbers whichever thread runs it and whatever ran before it.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// SplitMix64's finaliser: a bijection on u64 that spreads every input bit over the output.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A seed for the task named by `parts`, derived from `master`. Stable across platforms and
/// releases: FNV-1a over the bytes of each part (with a separator), mixed with the master seed.
pub fn derive(master: u64, parts: &[&str]) -> u64 {
    let mut h = mix(master);
    for part in parts {
        let mut fnv: u64 = 0xcbf2_9ce4_8422_2325;
        for &b in part.as_bytes() {
            fnv ^= u64::from(b);
            fnv = fnv.wrapping_mul(0x0000_0100_0000_01B3);
        }
        h = mix(h ^ fnv);
    }
    h
}

/// The generator for the task named by `parts`.
pub fn rng(master: u64, parts: &[&str]) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(derive(master, parts))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng;

    #[test]
    fn derivation_depends_on_every_part_and_order() {
        let a = derive(7, &["simulate", "walk", "maze"]);
        assert_eq!(a, derive(7, &["simulate", "walk", "maze"]));
        assert_ne!(a, derive(8, &["simulate", "walk", "maze"]));
        assert_ne!(a, derive(7, &["simulate", "maze", "walk"]));
        assert_ne!(a, derive(7, &["simulate", "walkmaze"]));
        assert_ne!(derive(0, &[]), derive(1, &[]));
    }

    #[test]
    fn same_task_same_stream() {
        let mut r1 = rng(42, &["x"]);
        let mut r2 = rng(42, &["x"]);
        for _ in 0..100 {
            assert_eq!(r1.next_u64(), r2.next_u64());
        }
    }
}
