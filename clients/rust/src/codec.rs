//! Packed little-endian array codecs of the protocol (F64LE, U8, U32LE).
//!
//! Every hot-path array travels as `bytes`. These helpers convert whole
//! slices at once: one output allocation, no per-element allocation.
//!
//! ```
//! use uavsim_client::codec;
//! let bytes = codec::encode_f64_le(&[0.25, 1.0]);
//! assert_eq!(bytes.len(), 16);
//! assert_eq!(codec::decode_f64_le(&bytes).unwrap(), vec![0.25, 1.0]);
//! ```

use bytes::Bytes;

use crate::error::{Error, Result};

/// Packs `values` as F64LE (8 bytes per value) into one buffer.
pub fn encode_f64_le(values: &[f64]) -> Bytes {
    let mut out = Vec::with_capacity(values.len() * 8);
    encode_f64_le_into(values, &mut out);
    Bytes::from(out)
}

/// Appends `values` as F64LE to `out` (reserving once).
pub fn encode_f64_le_into(values: &[f64], out: &mut Vec<u8>) {
    out.reserve(values.len() * 8);
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// Unpacks F64LE bytes. The length must be a multiple of 8.
pub fn decode_f64_le(bytes: &[u8]) -> Result<Vec<f64>> {
    let mut out = Vec::new();
    decode_f64_le_into(bytes, &mut out)?;
    Ok(out)
}

/// Unpacks F64LE bytes into `out`, replacing its contents and reusing its
/// allocation. The length must be a multiple of 8.
#[allow(clippy::manual_is_multiple_of)] // is_multiple_of needs Rust 1.87; MSRV is 1.85.
pub fn decode_f64_le_into(bytes: &[u8], out: &mut Vec<f64>) -> Result<()> {
    if bytes.len() % 8 != 0 {
        return Err(Error::protocol(format!(
            "F64LE array of {} bytes is not a multiple of 8",
            bytes.len()
        )));
    }
    out.clear();
    out.reserve(bytes.len() / 8);
    out.extend(
        bytes
            .chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("chunk of 8"))),
    );
    Ok(())
}

/// Unpacks U32LE bytes. The length must be a multiple of 4.
#[allow(clippy::manual_is_multiple_of)]
pub fn decode_u32_le(bytes: &[u8]) -> Result<Vec<u32>> {
    if bytes.len() % 4 != 0 {
        return Err(Error::protocol(format!(
            "U32LE array of {} bytes is not a multiple of 4",
            bytes.len()
        )));
    }
    Ok(bytes
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes(c.try_into().expect("chunk of 4")))
        .collect())
}

/// Packs flags as U8 (1 for true, 0 for false).
pub fn encode_bool_u8(flags: &[bool]) -> Bytes {
    Bytes::from(flags.iter().map(|&f| u8::from(f)).collect::<Vec<u8>>())
}

/// Unpacks U8 flags: any non-zero byte is true.
pub fn decode_bool_u8(bytes: &[u8]) -> Vec<bool> {
    bytes.iter().map(|&b| b != 0).collect()
}

/// Checks that a decoded array has `expected` values; `what` names the
/// field in the error.
pub(crate) fn check_len<T>(what: &str, values: &[T], expected: usize) -> Result<()> {
    if values.len() != expected {
        return Err(Error::protocol(format!(
            "{what}: expected {expected} values, got {}",
            values.len()
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn f64_round_trip_and_layout() {
        let v = [0.0, -1.5, f64::INFINITY, 1e-300, f64::MAX];
        let b = encode_f64_le(&v);
        assert_eq!(&b[8..16], &(-1.5f64).to_le_bytes());
        assert_eq!(decode_f64_le(&b).unwrap(), v);
        let mut reuse = Vec::with_capacity(64);
        decode_f64_le_into(&b, &mut reuse).unwrap();
        assert_eq!(reuse, v);
        assert_eq!(
            decode_f64_le(&[0u8; 7]).unwrap_err().code(),
            tonic::Code::Internal
        );
    }

    #[test]
    fn u32_and_u8() {
        let b: Vec<u8> = [1u32, 70000].iter().flat_map(|v| v.to_le_bytes()).collect();
        assert_eq!(decode_u32_le(&b).unwrap(), vec![1, 70000]);
        assert!(decode_u32_le(&[0u8; 3]).is_err());
        assert_eq!(&encode_bool_u8(&[true, false, true])[..], &[1, 0, 1]);
        assert_eq!(decode_bool_u8(&[0, 1, 2]), vec![false, true, true]);
    }
}
