//! How stored arrays are written: the f64 values of one or more series, byte-shuffled
//! (all first bytes, then all second bytes, ...) and compressed with zstd.
//!
//! Shuffling puts the slowly varying sign/exponent bytes of neighbouring samples next to
//! each other, which is what makes floating-point series compress (the filter HDF5 and
//! Blosc use). Values are kept as f64, bit for bit: results read back from the store equal
//! the library's exactly. Blobs written before compression (plain little-endian f64) are
//! still read.

/// Marks a compressed blob; plain blobs are bare f64 bytes.
const MAGIC: &[u8; 4] = b"QDZ1";

/// zstd level: 3 is zstd's default, the knee of its speed/size curve for such data.
const LEVEL: i32 = 3;

/// The stored form of `series`, one after another.
pub fn encode(series: &[&[f64]]) -> Vec<u8> {
    let n: usize = series.iter().map(|s| s.len()).sum();
    let mut planes = vec![0u8; n * 8];
    for (i, v) in series.iter().flat_map(|s| s.iter()).enumerate() {
        for (k, byte) in v.to_le_bytes().into_iter().enumerate() {
            planes[k * n + i] = byte;
        }
    }
    let mut out = MAGIC.to_vec();
    // Compressing an in-memory buffer cannot fail short of memory exhaustion.
    out.extend(zstd::bulk::compress(&planes, LEVEL).expect("zstd compresses a buffer"));
    out
}

/// The inverse of [`encode`] for `count` series of `len` values; an error (never a
/// panic) when the blob does not hold exactly that.
pub fn decode(bytes: &[u8], count: usize, len: usize) -> Result<Vec<Vec<f64>>, String> {
    let n = count * len;
    let flat: Vec<f64> = match bytes.strip_prefix(MAGIC) {
        Some(compressed) => {
            let planes = zstd::bulk::decompress(compressed, n * 8)
                .map_err(|e| format!("stored array does not decompress: {e}"))?;
            if planes.len() != n * 8 {
                return Err(format!(
                    "stored array holds {} values, expected {n}",
                    planes.len() / 8
                ));
            }
            (0..n)
                .map(|i| f64::from_le_bytes(std::array::from_fn(|k| planes[k * n + i])))
                .collect()
        }
        None if bytes.len() == n * 8 => bytes
            .chunks_exact(8)
            .map(|b| f64::from_le_bytes(b.try_into().unwrap_or([0; 8])))
            .collect(),
        None => {
            return Err(format!(
                "stored array has {} bytes, expected {}",
                bytes.len(),
                n * 8
            ))
        }
    };
    if len == 0 {
        return Ok(vec![Vec::new(); count]);
    }
    Ok(flat.chunks_exact(len).map(<[f64]>::to_vec).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_bit_for_bit_and_compresses_smooth_series() {
        let a: Vec<f64> = (0..10_000).map(|i| (i as f64 * 0.01).sin() * 0.3).collect();
        let b: Vec<f64> = vec![0.0, -0.0, f64::MIN_POSITIVE, f64::MAX, 1e-300, -7.25];
        let blob = encode(&[&a, &a]);
        assert!(
            blob.len() < a.len() * 2 * 8 * 3 / 4,
            "{} bytes for {} values",
            blob.len(),
            2 * a.len()
        );
        let back = decode(&blob, 2, a.len()).unwrap();
        assert!(back
            .iter()
            .all(|s| s.iter().zip(&a).all(|(x, y)| x.to_bits() == y.to_bits())));
        let back = decode(&encode(&[&b]), 1, b.len()).unwrap();
        assert!(back[0]
            .iter()
            .zip(&b)
            .all(|(x, y)| x.to_bits() == y.to_bits()));
        assert_eq!(
            decode(&encode(&[&[], &[]]), 2, 0).unwrap(),
            vec![Vec::<f64>::new(); 2]
        );
    }

    #[test]
    fn reads_plain_blobs_and_refuses_wrong_sizes() {
        let plain: Vec<u8> = [1.5f64, -2.0]
            .iter()
            .flat_map(|v| v.to_le_bytes())
            .collect();
        assert_eq!(decode(&plain, 1, 2).unwrap(), vec![vec![1.5, -2.0]]);
        assert!(decode(&plain, 1, 3).is_err());
        let blob = encode(&[&[1.0, 2.0, 3.0]]);
        assert!(decode(&blob, 1, 4).unwrap_err().contains("expected 4"));
        assert!(decode(&blob[..blob.len() - 2], 1, 3).is_err());
        assert!(decode(b"QDZ1garbage", 1, 3).is_err());
    }
}
