//! How strong the frame CRC is on the longest frame: every error pattern of 1 to 4 bits
//! anywhere in a 242-byte frame (a full layout-2 frame, the longest of either layout; CRC
//! field included) is detected.
//!
//! Checked exhaustively through the CRC's linearity: for messages of equal length,
//! crc(m ⊕ e) = crc(m) ⊕ crc(e) ⊕ crc(0), so an error is missed exactly when the XOR of the
//! per-bit syndromes of its flipped bits is zero. That turns C(1936, 4) ≈ 6·10¹¹ patterns into
//! one pass over the 1.9 million bit pairs.

use std::collections::HashMap;
use tire_io::protocol::{CRC_LEN, FRAME_CRC, MAX_FRAME_LEN};

fn syndromes() -> Vec<u32> {
    let data_len = MAX_FRAME_LEN - CRC_LEN;
    let zero = vec![0u8; data_len];
    let base = FRAME_CRC.checksum(&zero);
    let mut out = Vec::with_capacity(MAX_FRAME_LEN * 8);
    let mut e = zero.clone();
    for byte in 0..data_len {
        for bit in 0..8 {
            e[byte] = 1 << bit;
            out.push(FRAME_CRC.checksum(&e) ^ base);
            e[byte] = 0;
        }
    }
    // A flipped bit of the stored (little-endian) CRC changes the value compared against.
    for k in 0..CRC_LEN * 8 {
        out.push(1u32 << k);
    }
    out
}

#[test]
fn every_error_of_up_to_four_bits_in_a_full_frame_is_detected() {
    let s = syndromes();
    assert_eq!(MAX_FRAME_LEN, 242);
    assert_eq!(s.len(), 1936);
    // 1 bit: no zero syndrome.
    assert!(s.iter().all(|&x| x != 0));
    // 2 bits: syndromes pairwise distinct.
    let singles: HashMap<u32, usize> = s.iter().enumerate().map(|(i, &x)| (x, i)).collect();
    assert_eq!(singles.len(), s.len());
    // 3 bits: no pair XOR equals a third syndrome. 4 bits: no two pairs share an XOR.
    let mut pairs: HashMap<u32, (u16, u16)> = HashMap::with_capacity(s.len() * s.len() / 2);
    for i in 0..s.len() {
        for j in i + 1..s.len() {
            let x = s[i] ^ s[j];
            assert!(!singles.contains_key(&x), "3-bit error {i} {j} undetected");
            if let Some(&(a, b)) = pairs.get(&x) {
                panic!("4-bit error {a} {b} {i} {j} undetected");
            }
            pairs.insert(x, (i as u16, j as u16));
        }
    }
}
