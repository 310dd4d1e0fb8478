//! CRC-32 (IEEE 802.3, as in zlib and PNG): detects every single-byte
//! corruption of an actor file. The table holds one entry per nibble (64
//! bytes of a microcontroller's flash instead of a kilobyte for a byte table).

const TABLE: [u32; 16] = {
    let mut table = [0u32; 16];
    let mut i = 0;
    while i < 16 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 4 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
            k += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
};

/// Continues a CRC-32 over `bytes`: start from 0 and feed the pieces in
/// order to get the CRC-32 of their concatenation.
#[must_use]
pub fn crc32_update(crc: u32, bytes: &[u8]) -> u32 {
    let nibble = |c: u32| TABLE[(c & 0xF) as usize] ^ (c >> 4);
    !bytes
        .iter()
        .fold(!crc, |c, b| nibble(nibble(c ^ u32::from(*b))))
}

/// CRC-32 of `bytes`.
#[must_use]
pub fn crc32(bytes: &[u8]) -> u32 {
    crc32_update(0, bytes)
}

#[cfg(test)]
mod tests {
    use super::{crc32, crc32_update};

    #[test]
    fn matches_the_standard_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
        assert_eq!(crc32_update(crc32(b"1234"), b"56789"), 0xCBF4_3926);
    }
}
