//! API keys: created with `quakedrive keys create`, sent as `Authorization: Bearer KEY`,
//! stored as SHA-256 hashes. Every stored resource belongs to the key's tenant; another
//! tenant's ids answer 404. Anonymous access (tenant `anonymous`) only in the development
//! mode `--allow-anonymous`, which the server accepts on a loopback address only.

use axum::extract::FromRequestParts;
use axum::http::header;
use axum::http::request::Parts;
use sha2::{Digest, Sha256};

use super::error::ApiError;
use super::state::ApiState;
use crate::service::store::{now_rfc3339, Store};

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

/// A stored API key as listed (never the key itself: only its hash is kept).
#[derive(Debug, Clone, serde::Serialize, utoipa::ToSchema)]
pub struct KeyInfo {
    /// Its id (what `keys revoke` and `DELETE /v1/keys/{id}` take).
    pub id: String,
    /// Who or what uses it.
    pub name: String,
    /// The tenant whose resources it reaches.
    pub tenant: String,
    /// Whether it may manage keys (`/v1/keys`).
    pub admin: bool,
    /// When it was created (RFC 3339, UTC).
    pub created_at: String,
    /// When it was last used (to the minute), if ever.
    pub last_used_at: Option<String>,
    /// When it stops working, if ever.
    pub expires_at: Option<String>,
    /// When it was revoked, if it was.
    pub revoked_at: Option<String>,
}

/// A key to create.
#[derive(Debug, Clone, Default)]
pub struct NewKey {
    /// Who or what uses it.
    pub name: String,
    /// Its tenant.
    pub tenant: String,
    /// Whether it may manage keys.
    pub admin: bool,
    /// When it stops working (RFC 3339, UTC, as stored).
    pub expires_at: Option<String>,
}

/// How long a key's last use may be stale: a request writes it at most this often.
const LAST_USED_RESOLUTION: time::Duration = time::Duration::minutes(1);

fn key_info(r: &sqlx::any::AnyRow) -> KeyInfo {
    use sqlx::Row;
    KeyInfo {
        id: r.get("id"),
        name: r.get("name"),
        tenant: r.get("tenant"),
        admin: r.get::<i64, _>("admin") != 0,
        created_at: r.get("created_at"),
        last_used_at: r.get("last_used_at"),
        expires_at: r.get("expires_at"),
        revoked_at: r.get("revoked_at"),
    }
}

/// The tenant and rights of a key that works.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct KeyGrant {
    /// Its tenant.
    pub tenant: String,
    /// Whether it may manage keys.
    pub admin: bool,
}

impl Store {
    /// Creates a key and returns it (the only time it is seen) with its listing.
    pub async fn create_key(&self, new: &NewKey) -> Result<(String, KeyInfo), sqlx::Error> {
        let key = format!(
            "qd_{}{}",
            uuid::Uuid::new_v4().simple(),
            uuid::Uuid::new_v4().simple()
        );
        let info = KeyInfo {
            id: uuid::Uuid::new_v4().to_string(),
            name: new.name.clone(),
            tenant: new.tenant.clone(),
            admin: new.admin,
            created_at: now_rfc3339(),
            last_used_at: None,
            expires_at: new.expires_at.clone(),
            revoked_at: None,
        };
        sqlx::query(
            "INSERT INTO api_keys (id, name, tenant, key_sha256, created_at, expires_at, admin)
             VALUES ($1, $2, $3, $4, $5, $6, $7)",
        )
        .bind(&info.id)
        .bind(&info.name)
        .bind(&info.tenant)
        .bind(key_hash(&key))
        .bind(&info.created_at)
        .bind(&info.expires_at)
        .bind(i64::from(info.admin))
        .execute(self.pool())
        .await?;
        Ok((key, info))
    }

    /// What `key` may do, if it is one of ours, not revoked and not expired; notes its
    /// use (at most once a minute, so that reading does not write on every request).
    pub async fn grant_of_key(&self, key: &str) -> Result<Option<KeyGrant>, sqlx::Error> {
        use sqlx::Row;
        let now = now_rfc3339();
        let row = sqlx::query(
            "SELECT id, tenant, admin, last_used_at FROM api_keys
             WHERE key_sha256 = $1 AND revoked_at IS NULL AND (expires_at IS NULL OR expires_at > $2)",
        )
        .bind(key_hash(key))
        .bind(&now)
        .fetch_optional(self.pool())
        .await?;
        let Some(row) = row else { return Ok(None) };
        let last: Option<String> = row.get("last_used_at");
        let stale = time::OffsetDateTime::now_utc() - LAST_USED_RESOLUTION;
        let stale = crate::service::store::rfc3339(stale);
        if !matches!(last, Some(t) if t >= stale) {
            sqlx::query("UPDATE api_keys SET last_used_at = $1 WHERE id = $2")
                .bind(&now)
                .bind(row.get::<String, _>("id"))
                .execute(self.pool())
                .await?;
        }
        Ok(Some(KeyGrant {
            tenant: row.get("tenant"),
            admin: row.get::<i64, _>("admin") != 0,
        }))
    }

    /// A page of the keys, oldest first, after the key `after`.
    pub async fn list_keys(
        &self,
        after: Option<&str>,
        limit: i64,
    ) -> Result<Vec<KeyInfo>, sqlx::Error> {
        let rows = sqlx::query(
            "SELECT * FROM api_keys
             WHERE ($1 IS NULL OR (created_at, id) > (SELECT created_at, id FROM api_keys WHERE id = $1))
             ORDER BY created_at, id LIMIT $2",
        )
        .bind(after)
        .bind(limit)
        .fetch_all(self.pool())
        .await?;
        Ok(rows.iter().map(key_info).collect())
    }

    /// One key's listing.
    pub async fn key(&self, id: &str) -> Result<Option<KeyInfo>, sqlx::Error> {
        let row = sqlx::query("SELECT * FROM api_keys WHERE id = $1")
            .bind(id)
            .fetch_optional(self.pool())
            .await?;
        Ok(row.as_ref().map(key_info))
    }

    /// Revokes a key at once (every later request with it is refused); its listing, or
    /// none when there is no such key. Revoking twice keeps the first time.
    pub async fn revoke_key(&self, id: &str) -> Result<Option<KeyInfo>, sqlx::Error> {
        sqlx::query("UPDATE api_keys SET revoked_at = $1 WHERE id = $2 AND revoked_at IS NULL")
            .bind(now_rfc3339())
            .bind(id)
            .execute(self.pool())
            .await?;
        self.key(id).await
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
        // The scheme is case-insensitive (RFC 9110, 11.1).
        let key = value
            .to_str()
            .ok()
            .and_then(|v| v.split_once(' '))
            .filter(|(scheme, _)| scheme.eq_ignore_ascii_case("bearer"))
            .map(|(_, key)| key.trim())
            .ok_or_else(|| {
                ApiError::Unauthorized("the Authorization header must be `Bearer KEY`".into())
            })?;
        match state.shared.store.grant_of_key(key).await? {
            Some(grant) => {
                parts.extensions.insert(grant.clone());
                Ok(Tenant(grant.tenant))
            }
            None => Err(ApiError::Unauthorized(
                "unknown, revoked or expired API key".into(),
            )),
        }
    }
}

/// A request whose key may manage keys (the admin API); 403 for any other.
#[derive(Debug, Clone)]
pub struct Admin;

impl FromRequestParts<ApiState> for Admin {
    type Rejection = ApiError;

    async fn from_request_parts(
        parts: &mut Parts,
        state: &ApiState,
    ) -> Result<Self, Self::Rejection> {
        Tenant::from_request_parts(parts, state).await?;
        match parts.extensions.get::<KeyGrant>() {
            Some(grant) if grant.admin => Ok(Admin),
            _ => Err(ApiError::Forbidden(
                "managing keys needs an admin key (`quakedrive keys create --admin`)".into(),
            )),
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
