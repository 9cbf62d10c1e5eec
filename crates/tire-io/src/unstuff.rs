//! COBS decoding of one block (the bytes between two delimiters) into a separate buffer.
//!
//! The `cobs` crate decodes in place a byte at a time; a frame's samples hold many zero bytes,
//! so its runs are short and that loop was over half of the decode time (perf, `cargo bench -p
//! tire-io --bench codec`). Here each run is copied with one fixed-width move whenever it fits
//! ([`COPY_WIDTH`]), which needs [`COPY_WIDTH`] bytes of slack after both buffers: the move may
//! read bytes past the block and write past the run, and later runs overwrite what it wrote.
//! Results are identical to `cobs::decode_in_place` on every block (the unit tests below).

/// Bytes moved per run on the fast path; runs up to this length cost one move.
pub(crate) const COPY_WIDTH: usize = 32;

/// Decodes the COBS block `src[..len]` into `out` and returns the decoded length, or `None`
/// when a code byte points past the end of the block.
///
/// `src[..len]` must hold no zero byte (the decoder splits its input at delimiters) and
/// `out.len() >= len`. Bytes of `src` after `len` and of `out` after the returned length are
/// don't-care: giving both [`COPY_WIDTH`] bytes beyond `len` is what enables the fast path.
/// Never panics: the written position never passes the read position, so every index below
/// stays inside `out[..len]` on the slow path.
#[inline]
pub(crate) fn decode_block(src: &[u8], len: usize, out: &mut [u8]) -> Option<usize> {
    let len = len.min(src.len()).min(out.len());
    if (1..=SHORT_BLOCK).contains(&len) {
        return decode_short_block(&src[..len], out);
    }
    let (mut read, mut written) = (0, 0);
    while read < len {
        let code = usize::from(src[read]);
        let next = read + code;
        if code == 0 || next > len {
            return None;
        }
        let run = code - 1;
        let from = read + 1;
        if run <= COPY_WIDTH && from + COPY_WIDTH <= src.len() && written + COPY_WIDTH <= out.len()
        {
            out[written..written + COPY_WIDTH].copy_from_slice(&src[from..from + COPY_WIDTH]);
        } else {
            out[written..written + run].copy_from_slice(&src[from..next]);
        }
        written += run;
        read = next;
        // A block shorter than 254 data bytes stands for data followed by a zero, except the
        // last one, whose zero is the delimiter itself.
        if code != 0xFF && read < len {
            out[written] = 0;
            written += 1;
        }
    }
    Some(written)
}

/// Longest block that cannot hold a `0xFF` code (254 data bytes without a zero need a
/// 255-byte block); every frame of both layouts is one.
const SHORT_BLOCK: usize = 254;

/// [`decode_block`] for a block of at most [`SHORT_BLOCK`] bytes. Without `0xFF` codes every
/// code byte but the first stands for a zero one place earlier in the output, so the output is
/// the block shifted by one (one move), with a zero stored at each code's place: the walk along
/// the codes does one store per run instead of one move per run.
#[inline]
fn decode_short_block(block: &[u8], out: &mut [u8]) -> Option<usize> {
    let len = block.len();
    out[..len - 1].copy_from_slice(&block[1..]);
    let mut read = usize::from(block[0]);
    if read == 0 || read > len {
        return None;
    }
    while read < len {
        let code = usize::from(block[read]);
        let next = read + code;
        if code == 0 || next > len {
            return None;
        }
        out[read - 1] = 0;
        read = next;
    }
    Some(len - 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Reference: the `cobs` crate in place, as the decoder did before.
    fn reference(block: &[u8]) -> Option<Vec<u8>> {
        let mut buf = block.to_vec();
        cobs::decode_in_place(&mut buf)
            .ok()
            .map(|n| buf[..n].to_vec())
    }

    fn fast(block: &[u8], slack: usize) -> Option<Vec<u8>> {
        let mut src = block.to_vec();
        // Slack filled with non-zero garbage, so a move reading past the block shows.
        src.extend(core::iter::repeat_n(0xA5, slack));
        let mut out = vec![0x5A; block.len() + slack];
        decode_block(&src, block.len(), &mut out).map(|n| out[..n].to_vec())
    }

    fn encoded(data: &[u8]) -> Vec<u8> {
        let mut out = vec![0; cobs::max_encoding_length(data.len())];
        let n = cobs::encode(data, &mut out);
        out.truncate(n);
        out
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]

        #[test]
        fn valid_blocks_decode_as_the_cobs_crate_does(
            data in proptest::collection::vec(prop_oneof![Just(0u8), any::<u8>()], 0..600),
            slack in prop_oneof![Just(0usize), Just(COPY_WIDTH), 0..2 * COPY_WIDTH],
        ) {
            let block = encoded(&data);
            let ours = fast(&block, slack);
            prop_assert_eq!(ours.as_deref(), Some(&data[..]));
            prop_assert_eq!(ours, reference(&block));
        }

        #[test]
        fn arbitrary_blocks_decode_or_fail_as_the_cobs_crate_does(
            block in proptest::collection::vec(1u8..=255, 1..600),
            slack in prop_oneof![Just(0usize), Just(COPY_WIDTH), 0..2 * COPY_WIDTH],
        ) {
            prop_assert_eq!(fast(&block, slack), reference(&block));
        }
    }

    #[test]
    fn a_code_past_the_end_is_an_error_not_a_panic() {
        assert_eq!(decode_block(&[5, 1, 2], 3, &mut [0; 3]), None);
        assert_eq!(decode_block(&[0xFF; 10], 10, &mut [0; 4]), None);
    }
}
