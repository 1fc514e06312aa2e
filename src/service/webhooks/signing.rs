//! Signatures as the Standard Webhooks specification defines them: HMAC-SHA256 with the
//! subscription's secret over `{webhook-id}.{webhook-timestamp}.{body}`, sent as
//! `webhook-signature: v1,<base64>` (one entry per key that signs, space-separated, so
//! that a rotated secret keeps verifying during its grace period).

use base64::engine::general_purpose::STANDARD;
use base64::Engine;
use hmac::{Hmac, Mac};
use sha2::Sha256;

/// The prefix of secrets in their written form.
pub const SECRET_PREFIX: &str = "whsec_";
/// Receivers accept timestamps this far from their clock (every reference library) [s].
pub const TOLERANCE_S: i64 = 5 * 60;

/// A new secret: 32 random bytes, `whsec_` + base64.
pub fn new_secret() -> Result<String, String> {
    let mut key = [0u8; 32];
    getrandom::getrandom(&mut key).map_err(|e| format!("no randomness for a secret: {e}"))?;
    Ok(format!("{SECRET_PREFIX}{}", STANDARD.encode(key)))
}

/// The key bytes of a secret written `whsec_<base64>`; the error says what is wrong.
pub fn secret_key(secret: &str) -> Result<Vec<u8>, String> {
    let b64 = secret.strip_prefix(SECRET_PREFIX).ok_or_else(|| {
        format!("a secret is `{SECRET_PREFIX}` followed by base64 (24 to 64 bytes)")
    })?;
    let key = STANDARD
        .decode(b64)
        .map_err(|e| format!("the secret after `{SECRET_PREFIX}` is not base64: {e}"))?;
    if !(24..=64).contains(&key.len()) {
        return Err(format!(
            "the secret holds {} bytes; give 24 to 64 (the specification's range)",
            key.len()
        ));
    }
    Ok(key)
}

/// One `v1,<base64>` signature of a delivery under `key`.
pub fn sign(key: &[u8], id: &str, timestamp: i64, body: &[u8]) -> String {
    let mut mac = Hmac::<Sha256>::new_from_slice(key).expect("HMAC takes keys of any length");
    mac.update(id.as_bytes());
    mac.update(b".");
    mac.update(timestamp.to_string().as_bytes());
    mac.update(b".");
    mac.update(body);
    format!("v1,{}", STANDARD.encode(mac.finalize().into_bytes()))
}

/// Whether a `webhook-signature` header holds a valid `v1` signature under `secret` and
/// the timestamp is within [`TOLERANCE_S`] of `now_s`: what a receiver checks (the
/// comparison is constant-time). For the tests and docs/operations.md.
pub fn verify(
    secret: &str,
    id: &str,
    timestamp: i64,
    body: &[u8],
    header: &str,
    now_s: i64,
) -> bool {
    let Ok(key) = secret_key(secret) else {
        return false;
    };
    if (now_s - timestamp).abs() > TOLERANCE_S {
        return false;
    }
    let Some(expected) = sign(&key, id, timestamp, body)
        .strip_prefix("v1,")
        .and_then(|b| STANDARD.decode(b).ok())
    else {
        return false;
    };
    header
        .split(' ')
        .filter_map(|s| s.strip_prefix("v1,"))
        .any(|given| {
            let Ok(given) = STANDARD.decode(given) else {
                return false;
            };
            let mut mac = Hmac::<Sha256>::new_from_slice(&key).expect("any key length");
            mac.update(id.as_bytes());
            mac.update(b".");
            mac.update(timestamp.to_string().as_bytes());
            mac.update(b".");
            mac.update(body);
            given.len() == expected.len() && mac.verify_slice(&given).is_ok()
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The specification's reference vector (standard-webhooks, libraries/rust).
    #[test]
    fn golden_vector() {
        let secret = "whsec_C2FVsBQIhrscChlQIMV+b5sSYspob7oD";
        let (id, ts) = ("msg_27UH4WbU6Z5A5EzD8u03UvzRbpk", 1649367553);
        let body = br#"{"email":"test@example.com","username":"test_user"}"#;
        let key = secret_key(secret).unwrap();
        assert_eq!(
            sign(&key, id, ts, body),
            "v1,tZ1I4/hDygAJgO5TYxiSd6Sd0kDW6hPenDe+bTa3Kkw="
        );
        let header = sign(&key, id, ts, body);
        assert!(verify(secret, id, ts, body, &header, ts + 10));
        // Another entry first (a rotated key) does not hide the valid one.
        assert!(verify(
            secret,
            id,
            ts,
            body,
            &format!("v1,AAAA {header}"),
            ts
        ));
        assert!(!verify(secret, id, ts, body, &header, ts + TOLERANCE_S + 1));
        assert!(!verify(secret, id, ts + 1, body, &header, ts));
        assert!(!verify(secret, id, ts, b"{}", &header, ts));
    }

    #[test]
    fn secrets() {
        let s = new_secret().unwrap();
        assert_eq!(secret_key(&s).unwrap().len(), 32);
        assert_ne!(s, new_secret().unwrap());
        assert!(secret_key("C2FVsBQIhrscChlQIMV+b5sSYspob7oD").is_err());
        assert!(secret_key("whsec_!!!").is_err());
        assert!(secret_key("whsec_AAAA").unwrap_err().contains("3 bytes"));
    }
}
