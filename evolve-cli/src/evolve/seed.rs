//! The seeds of a run's parts.

/// A seed for one part of a run (generation, candidate, ...), derived from
/// the run's seed. The run's seed is scrambled before the first part joins
/// it: xor-ing them directly gave run 1's generation 0 the seeds of run 0's
/// generation 1, so runs with different seeds trained identical candidates.
pub(super) fn derive_seed(seed: u64, parts: &[u64]) -> u64 {
    let scramble = |mut h: u64| {
        h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
        h ^ (h >> 33)
    };
    let mut h = scramble(seed ^ 0x9e37_79b9_7f4a_7c15);
    for p in parts {
        h = scramble(h ^ p);
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashSet;

    #[test]
    fn derived_seeds_do_not_collide_across_runs() {
        let mut seen = HashSet::new();
        for seed in 0..8u64 {
            for it in 0..8u64 {
                for c in 0..8u64 {
                    for attempt in 0..3u64 {
                        assert!(
                            seen.insert(derive_seed(seed, &[it, c, attempt])),
                            "seed {seed}, generation {it}, candidate {c}, attempt {attempt}"
                        );
                    }
                }
            }
        }
    }
}
