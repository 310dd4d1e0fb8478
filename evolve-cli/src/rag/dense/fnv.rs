//! The hash of the index cache's key and the model's fingerprint.

/// 64-bit FNV-1a over several byte strings (each length-prefixed, so that
/// moving a byte from one to the next changes the hash).
pub fn fnv1a(parts: &[&[u8]]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |b: u8| {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    };
    for p in parts {
        (p.len() as u64)
            .to_le_bytes()
            .into_iter()
            .for_each(&mut eat);
        p.iter().copied().for_each(&mut eat);
    }
    h
}
