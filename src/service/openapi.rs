//! The OpenAPI 3.1 document, generated from the handlers' annotations by utoipa and
//! served at `/openapi.json` with an interactive Swagger UI at `/docs` whose scripts are
//! bundled in the binary (no CDN: it works on an isolated network).
//!
//! `openapi/openapi.json` in the repository is this document as `quakedrive openapi`
//! prints it; a test fails when the two differ.

use serde::Serialize;
use utoipa::openapi::security::{HttpAuthScheme, HttpBuilder, SecurityScheme};
use utoipa::{Modify, OpenApi};

/// An error, as every endpoint answers it (`application/problem+json`, RFC 9457).
#[derive(Debug, Serialize, utoipa::ToSchema)]
#[schema(example = json!({"type": "about:blank", "title": "Bad request", "status": 400,
    "detail": "vehicles[1]: speed_m_s = 50 is out of range: give 0 to 40"}))]
pub struct Problem {
    /// Always `about:blank`: the status says the kind.
    #[serde(rename = "type")]
    pub kind: String,
    /// The status in words.
    pub title: String,
    /// The HTTP status.
    pub status: u16,
    /// What went wrong and what to do, naming the field, file or line.
    pub detail: String,
}

/// Adds the bearer-key scheme every `/v1` endpoint uses.
struct BearerKeys;

impl Modify for BearerKeys {
    fn modify(&self, openapi: &mut utoipa::openapi::OpenApi) {
        let components = openapi.components.get_or_insert_with(Default::default);
        components.add_security_scheme(
            "api_key",
            SecurityScheme::Http(
                HttpBuilder::new()
                    .scheme(HttpAuthScheme::Bearer)
                    .description(Some(
                        "A key from `quakedrive keys create`, as `Authorization: Bearer KEY`. \
                         Not needed in the development mode (`--allow-anonymous`, loopback only).",
                    ))
                    .build(),
            ),
        );
    }
}

/// The document's frame; the paths come from the router (see `api::routes`).
#[derive(OpenApi)]
#[openapi(
    info(
        title = "quakedrive",
        description = "Which vehicles on a bridge are at risk during an earthquake: the vehicle seismic \
            response model of Parajuli, Kiyono and Yatsumoto as a service. Upload ground motions and \
            bridge deck responses, define vehicles, submit simulations (queued jobs), read their risk \
            summaries and time histories. Errors are application/problem+json documents naming the field, \
            file or line.",
        license(name = "MIT OR Apache-2.0")
    ),
    modifiers(&BearerKeys),
    security(("api_key" = [])),
    components(schemas(Problem)),
    tags(
        (name = "simulations", description = "Simulation jobs: submit, follow, cancel, read results"),
        (name = "studies", description = "Studies: many runs as one job (speed, origin and PGA sweeps, traffic snapshots), their curves, fragility and ranking"),
        (name = "ground-motions", description = "Earthquake records, with their intensity measures"),
        (name = "bridges", description = "Bridges (deck node tables) and their deck responses"),
        (name = "vehicles", description = "The paper's presets and your custom vehicles"),
        (name = "operations", description = "Health, readiness, metrics")
    )
)]
pub struct ApiDoc;

/// The complete document, as served and as committed in `openapi/openapi.json`.
pub fn document() -> utoipa::openapi::OpenApi {
    super::api::routes().split_for_parts().1
}

/// [`document`] as the pretty JSON committed in the repository (with a final newline).
pub fn document_json() -> String {
    let mut text = document()
        .to_pretty_json()
        .unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"));
    text.push('\n');
    text
}
