//! Cursor paging, the same for every collection: `limit` (1 to 500, default 50) and
//! `after` (the last id of the previous page); a page answers `items` and `next_after`,
//! the cursor of the next page, null on the last.

use serde::Deserialize;

use super::error::ApiError;

/// Most items of one page.
pub const MAX_LIMIT: i64 = crate::bounds::PAGE_LIMIT.max as i64;

/// The paging query of a listing.
#[derive(Debug, Deserialize, utoipa::IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct PageQuery {
    /// At most this many (1 to 500, default 50).
    pub limit: Option<i64>,
    /// The cursor: `next_after` of the previous page (its last id).
    pub after: Option<String>,
}

impl PageQuery {
    /// The page size; a 400 naming the range when out of it.
    pub fn limit(&self) -> Result<i64, ApiError> {
        let limit = self.limit.unwrap_or(50);
        if !(1..=MAX_LIMIT).contains(&limit) {
            return Err(ApiError::BadRequest(format!(
                "limit = {limit}: give 1 to {MAX_LIMIT}"
            )));
        }
        Ok(limit)
    }
}

/// The cursor of the page after `items` (none when the page is not full).
pub fn next_after<T>(items: &[T], limit: i64, id: impl Fn(&T) -> String) -> Option<String> {
    (items.len() as i64 == limit)
        .then(|| items.last().map(id))
        .flatten()
}

/// The statement of a page of the tenant's rows of `table` in creation order: binds
/// `$1` the cursor (the last id of the previous page, or null), `$2` the page size and
/// `$3` the tenant. Every listing of inputs pages through it, so they page alike.
pub fn page_sql(table: &str, columns: &str) -> String {
    format!(
        "SELECT {columns} FROM {table}
         WHERE tenant = $3
           AND ($1 IS NULL OR (created_at, id) > (SELECT created_at, id FROM {table} WHERE id = $1 AND tenant = $3))
         ORDER BY created_at, id LIMIT $2"
    )
}
