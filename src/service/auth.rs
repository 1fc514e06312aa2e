//! API keys: created with `quakedrive keys create`, sent as `Authorization: Bearer KEY`,
//! stored as SHA-256 hashes. Every stored resource belongs to the key's tenant; another
//! tenant's ids answer 404. Anonymous access (tenant `anonymous`) only in the development
//! mode `--allow-anonymous`, which the server accepts on a loopback address only.

use axum::extract::FromRequestParts;
use axum::http::header;
use axum::http::request::Parts;
use sha2::{Digest, Sha256};

use super::api::ApiState;
use super::error::ApiError;
use super::store::{now_rfc3339, Store};

/// The tenant of the request's API key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Tenant(pub String);

/// The tenant of anonymous requests in the development mode.
pub const ANONYMOUS: &str = "anonymous";

/// Hex SHA-256 of a key: what the database keeps.
pub fn key_hash(key: &str) -> String {
    Sha256::digest(key.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

impl Store {
    /// Creates a key for `tenant` named `name` and returns it (the only time it is seen).
    pub async fn create_key(&self, name: &str, tenant: &str) -> Result<String, sqlx::Error> {
        let key = format!(
            "qd_{}{}",
            uuid::Uuid::new_v4().simple(),
            uuid::Uuid::new_v4().simple()
        );
        sqlx::query("INSERT INTO api_keys (id, name, tenant, key_sha256, created_at) VALUES ($1, $2, $3, $4, $5)")
            .bind(uuid::Uuid::new_v4().to_string())
            .bind(name)
            .bind(tenant)
            .bind(key_hash(&key))
            .bind(now_rfc3339())
            .execute(self.pool())
            .await?;
        Ok(key)
    }

    /// The tenant of `key`, if it is one of ours.
    pub async fn tenant_of_key(&self, key: &str) -> Result<Option<String>, sqlx::Error> {
        sqlx::query_scalar("SELECT tenant FROM api_keys WHERE key_sha256 = $1")
            .bind(key_hash(key))
            .fetch_optional(self.pool())
            .await
    }
}

impl FromRequestParts<ApiState> for Tenant {
    type Rejection = ApiError;

    async fn from_request_parts(
        parts: &mut Parts,
        state: &ApiState,
    ) -> Result<Self, Self::Rejection> {
        let Some(value) = parts.headers.get(header::AUTHORIZATION) else {
            if state.anonymous {
                return Ok(Tenant(ANONYMOUS.to_owned()));
            }
            return Err(ApiError::Unauthorized(
                "give an API key as `Authorization: Bearer KEY` (create one with `quakedrive keys create --name NAME`)".into(),
            ));
        };
        let key = value
            .to_str()
            .ok()
            .and_then(|v| v.strip_prefix("Bearer "))
            .map(str::trim)
            .ok_or_else(|| {
                ApiError::Unauthorized("the Authorization header must be `Bearer KEY`".into())
            })?;
        match state.shared.store.tenant_of_key(key).await? {
            Some(tenant) => Ok(Tenant(tenant)),
            None => Err(ApiError::Unauthorized("unknown API key".into())),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::key_hash;

    #[test]
    fn keys_are_hashed_with_sha256() {
        // SHA-256("abc") from FIPS 180-2, appendix B.1.
        assert_eq!(
            key_hash("abc"),
            "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"
        );
    }
}
