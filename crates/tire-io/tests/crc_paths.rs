//! The CRC the frames use (`frame_crc`: the CPU's CRC-32C instruction where there is one)
//! equals the portable software path (`FRAME_CRC`, slice-by-16) bit for bit.

use proptest::prelude::*;
use tire_io::protocol::{FRAME_CRC, MAX_FRAME_LEN, frame_crc};

#[test]
fn both_paths_give_the_documented_check_value() {
    assert_eq!(frame_crc(b"123456789"), 0xE306_9283);
    assert_eq!(FRAME_CRC.checksum(b"123456789"), 0xE306_9283);
    assert_eq!(frame_crc(&[]), FRAME_CRC.checksum(&[]));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(4000))]

    /// Random bytes, every length up to a few frames and every start alignment (the
    /// instruction path handles unaligned heads and short tails separately).
    #[test]
    fn hardware_and_software_crc_agree_on_random_data(
        data in proptest::collection::vec(any::<u8>(), 0..4 * MAX_FRAME_LEN + 64),
        skip in 0usize..16,
    ) {
        let bytes = &data[skip.min(data.len())..];
        prop_assert_eq!(frame_crc(bytes), FRAME_CRC.checksum(bytes));
    }
}

#[test]
fn every_length_of_one_buffer_agrees() {
    let data: Vec<u8> = (0..2048u32)
        .map(|i| (i.wrapping_mul(2_654_435_761) >> 24) as u8)
        .collect();
    for len in 0..data.len() {
        assert_eq!(
            frame_crc(&data[..len]),
            FRAME_CRC.checksum(&data[..len]),
            "len {len}"
        );
    }
}
