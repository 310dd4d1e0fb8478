//! The actor partition: a flash region of its own on each board, holding one
//! actor file behind a small header, so a new actor is flashed without
//! rebuilding the firmware. [`BOARDS`] is the one table of memory maps: the
//! firmware's linker script is generated from it and `corral export
//! --partition` writes images for it, so the two cannot disagree.
//!
//! | offset | bytes | field |
//! |---|---|---|
//! | 0 | 4 | magic `CRLP` |
//! | 4 | 2 | partition format version (1) |
//! | 6 | 1 | board id ([`Board::id`]) |
//! | 7 | 1 | reserved, zero |
//! | 8 | 4 | actor file length `A` |
//! | 12 | 4 | CRC-32 of bytes 0 to 11 followed by the actor file |
//! | 16 | `A` | the actor file (4-byte aligned, read in place) |
//! | 16 + `A` | | erased flash (`0xFF`) to the end of the partition |

use crate::num::crc32::{crc32, crc32_update};
use core::fmt;

/// The partition format version this core reads and writes.
pub const PARTITION_FORMAT_VERSION: u16 = 1;
/// Bytes before the actor file in a partition.
pub const PARTITION_HEADER: usize = 16;
const MAGIC: [u8; 4] = *b"CRLP";

/// A span of a board's address space.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Region {
    /// First address.
    pub origin: u32,
    /// Length in bytes.
    pub length: u32,
}

/// A board the firmware is built for: its memory map and how it is reached.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Board {
    /// The name used by `corral export --partition` and the firmware's features.
    pub name: &'static str,
    /// The id a partition image records, so one board's image is refused by another.
    pub id: u8,
    /// probe-rs's chip name, for `probe-rs download` (`None`: QEMU only).
    pub chip: Option<&'static str>,
    /// QEMU's machine for the same memory map.
    pub qemu_machine: &'static str,
    /// Rust target of the board's core.
    pub target: &'static str,
    /// Flash for the firmware itself (the vector table at its origin).
    pub firmware: Region,
    /// Flash for the actor partition: whole erase sectors or pages of their own.
    pub partition: Region,
    /// RAM (the stack starts at its end).
    pub ram: Region,
    /// Device interrupts the chip's vector table has room for.
    pub interrupts: u16,
}

/// The boards the firmware is built for.
pub const BOARDS: [Board; 3] = [
    // Sectors 0-4 (4 x 16 KiB + 64 KiB) hold the firmware, sector 5
    // (128 KiB) the actor; the 64 KiB of CCM RAM are left unused.
    Board {
        name: "stm32f405",
        id: 1,
        chip: Some("STM32F405RGTx"),
        qemu_machine: "netduinoplus2",
        target: "thumbv7em-none-eabihf",
        firmware: Region {
            origin: 0x0800_0000,
            length: 128 * 1024,
        },
        partition: Region {
            origin: 0x0802_0000,
            length: 128 * 1024,
        },
        ram: Region {
            origin: 0x2000_0000,
            length: 128 * 1024,
        },
        interrupts: 82,
    },
    // The last 32 pages of 1 KiB hold the actor.
    Board {
        name: "nrf51822",
        id: 2,
        chip: Some("nRF51822_xxAA"),
        qemu_machine: "microbit",
        target: "thumbv6m-none-eabi",
        firmware: Region {
            origin: 0,
            length: 224 * 1024,
        },
        partition: Region {
            origin: 0x0003_8000,
            length: 32 * 1024,
        },
        ram: Region {
            origin: 0x2000_0000,
            length: 16 * 1024,
        },
        interrupts: 26,
    },
    // QEMU's Cortex-M4F FPGA image, kept for its instruction counts.
    Board {
        name: "mps2-an386",
        id: 3,
        chip: None,
        qemu_machine: "mps2-an386",
        target: "thumbv7em-none-eabihf",
        firmware: Region {
            origin: 0,
            length: 3 * 1024 * 1024,
        },
        partition: Region {
            origin: 0x0030_0000,
            length: 1024 * 1024,
        },
        ram: Region {
            origin: 0x2000_0000,
            length: 4 * 1024 * 1024,
        },
        interrupts: 32,
    },
];

/// The board called `name`, if the firmware is built for it.
#[must_use]
pub fn board(name: &str) -> Option<&'static Board> {
    BOARDS.iter().find(|b| b.name == name)
}

/// Why a partition holds no usable actor file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[non_exhaustive]
pub enum PartitionError {
    /// The header is erased flash (all `0xFF`) or never written (all zero):
    /// no actor has been flashed.
    Empty,
    /// The partition does not start with `CRLP`.
    BadMagic,
    /// A partition format version this core does not read.
    UnsupportedVersion {
        /// Version in the header.
        found: u16,
    },
    /// The image was written for another board.
    OtherBoard {
        /// Board id in the header.
        found: u8,
        /// This board's id.
        expected: u8,
    },
    /// The reserved byte is not zero.
    ReservedNotZero,
    /// The actor file does not fit in the partition.
    Length {
        /// Actor bytes the header declares.
        declared: u32,
        /// Bytes the partition has after its header.
        room: u32,
    },
    /// The checksum does not match: the image is corrupt.
    ChecksumMismatch {
        /// Checksum in the header.
        stored: u32,
        /// Checksum of the header and actor bytes.
        computed: u32,
    },
    /// The output is too small for the board's partition.
    OutputTooSmall {
        /// Bytes needed.
        needed: u32,
    },
}

impl fmt::Display for PartitionError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Empty => write!(f, "the actor partition is empty (no actor flashed)"),
            Self::BadMagic => write!(f, "the actor partition does not start with CRLP"),
            Self::UnsupportedVersion { found } => {
                write!(f, "actor partition format version {found} is not supported")
            }
            Self::OtherBoard { found, expected } => write!(
                f,
                "the actor partition was written for board id {found}, this board is {expected}"
            ),
            Self::ReservedNotZero => write!(f, "the actor partition's reserved byte is not zero"),
            Self::Length { declared, room } => write!(
                f,
                "the actor partition declares a {declared}-byte actor, it has room for {room}"
            ),
            Self::ChecksumMismatch { stored, computed } => write!(
                f,
                "the actor partition is corrupt (checksum {stored:08x}, computed {computed:08x})"
            ),
            Self::OutputTooSmall { needed } => {
                write!(f, "a partition image for this board takes {needed} bytes")
            }
        }
    }
}

impl core::error::Error for PartitionError {}

fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// The actor file inside `partition` (the board's whole partition region),
/// after checking the header in the order of the error variants. The actor
/// file itself is then for [`crate::Actor::parse`] to check.
pub fn read_partition<'p>(partition: &'p [u8], board: &Board) -> Result<&'p [u8], PartitionError> {
    let Some(header) = partition.get(..PARTITION_HEADER) else {
        return Err(PartitionError::Length {
            declared: 0,
            room: 0,
        });
    };
    if header.iter().all(|b| *b == 0xFF) || header.iter().all(|b| *b == 0) {
        return Err(PartitionError::Empty);
    }
    if header[..4] != MAGIC {
        return Err(PartitionError::BadMagic);
    }
    let version = u16::from_le_bytes([header[4], header[5]]);
    if version != PARTITION_FORMAT_VERSION {
        return Err(PartitionError::UnsupportedVersion { found: version });
    }
    if header[6] != board.id {
        return Err(PartitionError::OtherBoard {
            found: header[6],
            expected: board.id,
        });
    }
    if header[7] != 0 {
        return Err(PartitionError::ReservedNotZero);
    }
    let declared = u32_at(header, 8);
    let room = (partition.len() - PARTITION_HEADER) as u32;
    let Some(actor) = partition
        .get(PARTITION_HEADER..)
        .and_then(|rest| rest.get(..declared as usize))
    else {
        return Err(PartitionError::Length { declared, room });
    };
    let stored = u32_at(header, 12);
    let computed = crc32_update(crc32(&header[..12]), actor);
    if stored != computed {
        return Err(PartitionError::ChecksumMismatch { stored, computed });
    }
    Ok(actor)
}

/// Bytes of `board`'s partition image: the whole partition region.
#[must_use]
pub fn partition_len(board: &Board) -> usize {
    board.partition.length as usize
}

/// Writes the partition image of `actor` (an actor file's bytes) for `board`
/// into `out`, which must hold [`partition_len`] bytes: header, actor, then
/// erased flash. Returns the image.
pub fn write_partition<'o>(
    actor: &[u8],
    board: &Board,
    out: &'o mut [u8],
) -> Result<&'o [u8], PartitionError> {
    let len = partition_len(board);
    let room = board.partition.length - PARTITION_HEADER as u32;
    if actor.len() > room as usize {
        return Err(PartitionError::Length {
            declared: u32::try_from(actor.len()).unwrap_or(u32::MAX),
            room,
        });
    }
    let Some(out) = out.get_mut(..len) else {
        return Err(PartitionError::OutputTooSmall { needed: len as u32 });
    };
    out.fill(0xFF);
    out[..4].copy_from_slice(&MAGIC);
    out[4..6].copy_from_slice(&PARTITION_FORMAT_VERSION.to_le_bytes());
    out[6] = board.id;
    out[7] = 0;
    out[8..12].copy_from_slice(&(actor.len() as u32).to_le_bytes());
    let crc = crc32_update(crc32(&out[..12]), actor);
    out[12..16].copy_from_slice(&crc.to_le_bytes());
    out[PARTITION_HEADER..PARTITION_HEADER + actor.len()].copy_from_slice(actor);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(actor: &[u8], board: &Board) -> std::vec::Vec<u8> {
        let mut out = std::vec![0; partition_len(board)];
        write_partition(actor, board, &mut out).unwrap();
        out
    }

    #[test]
    fn boards_are_consistent() {
        for (k, b) in BOARDS.iter().enumerate() {
            assert_eq!(board(b.name), Some(b));
            assert!(BOARDS[..k].iter().all(|o| o.id != b.id && o.name != b.name));
            let end = |r: Region| u64::from(r.origin) + u64::from(r.length);
            // The partition follows the firmware and neither overlaps RAM.
            assert!(
                end(b.firmware) <= u64::from(b.partition.origin),
                "{}",
                b.name
            );
            assert!(end(b.partition) <= u64::from(b.ram.origin), "{}", b.name);
            assert_eq!(b.partition.origin % 4, 0);
        }
        assert_eq!(board("esp32"), None);
    }

    #[test]
    fn round_trip_and_every_error() {
        let b = &BOARDS[1];
        let actor = [7u8; 100];
        let img = image(&actor, b);
        assert_eq!(img.len(), 32 * 1024);
        assert_eq!(read_partition(&img, b), Ok(&actor[..]));
        assert!(img[PARTITION_HEADER + 100..].iter().all(|v| *v == 0xFF));
        let err = |f: &dyn Fn(&mut [u8])| {
            let mut bad = img.clone();
            f(&mut bad);
            read_partition(&bad, b).unwrap_err()
        };
        assert_eq!(err(&|p| p.fill(0xFF)), PartitionError::Empty);
        assert_eq!(err(&|p| p.fill(0)), PartitionError::Empty);
        assert_eq!(err(&|p| p[0] = b'X'), PartitionError::BadMagic);
        assert_eq!(
            err(&|p| p[4] = 2),
            PartitionError::UnsupportedVersion { found: 2 }
        );
        assert_eq!(
            read_partition(&img, &BOARDS[0]).unwrap_err(),
            PartitionError::OtherBoard {
                found: 2,
                expected: 1
            }
        );
        assert_eq!(err(&|p| p[7] = 1), PartitionError::ReservedNotZero);
        assert_eq!(
            err(&|p| p[8..12].copy_from_slice(&40_000u32.to_le_bytes())),
            PartitionError::Length {
                declared: 40_000,
                room: 32 * 1024 - 16
            }
        );
        assert!(matches!(
            err(&|p| p[PARTITION_HEADER + 3] ^= 1),
            PartitionError::ChecksumMismatch { .. }
        ));
        assert!(matches!(
            err(&|p| p[9] = 1),
            PartitionError::ChecksumMismatch { .. }
        ));
        assert!(read_partition(&img[..10], b).is_err());
        let too_big = std::vec![0u8; 32 * 1024];
        assert!(matches!(
            write_partition(&too_big, b, &mut std::vec![0; 32 * 1024]),
            Err(PartitionError::Length { .. })
        ));
        assert_eq!(
            write_partition(&actor, b, &mut [0; 64]).unwrap_err(),
            PartitionError::OutputTooSmall { needed: 32 * 1024 }
        );
        for e in [PartitionError::Empty, PartitionError::BadMagic] {
            assert!(e.to_string().contains("actor partition"));
        }
    }
}
