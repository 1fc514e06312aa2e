//! The OpenAPI 3.1 document, generated from the handlers' annotations by utoipa and
//! served at `/openapi.json` with an interactive Swagger UI at `/docs` whose scripts are
//! bundled in the binary (no CDN: it works on an isolated network).
//!
//! `openapi/openapi.json` in the repository is this document as `quakedrive openapi`
//! prints it (`api::document_json`); a test fails when the two differ.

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
    components(schemas(Problem, super::jobs::JobKind, super::jobs::JobOrder)),
    tags(
        (name = "simulations", description = "Simulation jobs: submit, follow, cancel, read results"),
        (name = "keys", description = "API keys (admin keys only): list, create, revoke"),
        (name = "jobs", description = "Every job of yours, whatever its kind, listed and filtered"),
        (name = "studies", description = "Studies: many runs as one job (speed, origin and PGA sweeps, traffic snapshots), their curves, fragility and ranking"),
        (name = "ground-motions", description = "Earthquake records, with their intensity measures"),
        (name = "bridges", description = "Bridges (deck node tables) and their deck responses"),
        (name = "vehicles", description = "The paper's presets and your custom vehicles"),
        (name = "service", description = "Bridges in service: their modal model, supports and sections, their current traffic, the advice in force"),
        (name = "events", description = "Earthquake events: every bridge in service assessed with closure advice; the closure policy; the tenant's event stream"),
        (name = "webhooks", description = "Webhook subscriptions: signed (Standard Webhooks), durable deliveries with retries, their log and redelivery"),
        (name = "operations", description = "Health, readiness, metrics")
    )
)]
pub struct ApiDoc;

/// Completes the document the router made from the annotations: the errors every
/// operation declares, and flattened schemas merged into the objects they mean.
pub fn finish(api: &mut utoipa::openapi::OpenApi) {
    declare_common_errors(api);
    merge_flattened_objects(api);
    state_ranges(api);
}

/// The ranges of [`crate::bounds`] as the schemas' and query parameters' `minimum` and
/// `maximum` (`exclusiveMinimum`, `exclusiveMaximum`): the validation's own numbers.
fn state_ranges(api: &mut utoipa::openapi::OpenApi) {
    use crate::bounds::{QUERY_RANGES, SCHEMA_RANGES};
    let mut doc = serde_json::to_value(&*api).expect("the OpenAPI document serializes");
    for (schema, property, range) in SCHEMA_RANGES {
        let node = &mut doc["components"]["schemas"][*schema];
        assert!(
            node.is_object(),
            "bounds::SCHEMA_RANGES names no schema {schema}"
        );
        let found = for_properties(node, property, &mut |p| bound(p, range));
        assert!(
            found,
            "bounds::SCHEMA_RANGES: {schema} has no number {property}"
        );
    }
    for (path, item) in doc["paths"].as_object_mut().into_iter().flatten() {
        for op in item
            .as_object_mut()
            .into_iter()
            .flat_map(|m| m.values_mut())
        {
            let params = op.get_mut("parameters").and_then(|p| p.as_array_mut());
            for param in params.into_iter().flatten() {
                if param["in"] != "query" {
                    continue;
                }
                let name = param["name"].as_str().unwrap_or_default().to_owned();
                if let Some((_, _, range)) = QUERY_RANGES
                    .iter()
                    .find(|(p, n, _)| *n == name && (*p == "*" || p == path))
                {
                    bound(&mut param["schema"], range);
                }
            }
        }
    }
    *api = serde_json::from_value(doc)
        .unwrap_or_else(|e| panic!("the bounded OpenAPI document reads back: {e}"));
}

/// Calls `f` on each property `name` (`*`: each numeric one) of the object `node`, or of
/// the objects of its `oneOf`; whether there was one.
fn for_properties(
    node: &mut serde_json::Value,
    name: &str,
    f: &mut dyn FnMut(&mut serde_json::Value),
) -> bool {
    let mut found = false;
    if let Some(props) = node.get_mut("properties").and_then(|p| p.as_object_mut()) {
        for (key, p) in props.iter_mut() {
            if (name == "*" && is_number(p)) || key == name {
                f(p);
                found = true;
            }
        }
    }
    let branches = node.get_mut("oneOf").and_then(|b| b.as_array_mut());
    for branch in branches.into_iter().flatten() {
        found |= for_properties(branch, name, f);
    }
    found
}

/// Whether a schema is a number (or an array of numbers, or either nullable).
fn is_number(node: &serde_json::Value) -> bool {
    if node.get("items").is_some() {
        return is_number(&node["items"]);
    }
    let numeric = |t: &serde_json::Value| t == "number" || t == "integer";
    match &node["type"] {
        serde_json::Value::Array(types) => types.iter().any(numeric),
        t => numeric(t),
    }
}

/// States `range` on a number, or on the innermost items of an array.
fn bound(node: &mut serde_json::Value, range: &crate::bounds::Range) {
    if node.get("items").is_some() {
        return bound(&mut node["items"], range);
    }
    let integer = node["type"] == "integer"
        || node["type"]
            .as_array()
            .is_some_and(|t| t.iter().any(|t| t == "integer"));
    let number = |v: f64| -> serde_json::Value {
        if integer {
            (v as i64).into()
        } else {
            v.into()
        }
    };
    let Some(map) = node.as_object_mut() else {
        return;
    };
    for key in ["minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"] {
        map.remove(key);
    }
    let low = if range.min_exclusive {
        "exclusiveMinimum"
    } else {
        "minimum"
    };
    let high = if range.max_exclusive {
        "exclusiveMaximum"
    } else {
        "maximum"
    };
    map.insert(low.into(), number(range.min));
    map.insert(high.into(), number(range.max));
}

/// `#[serde(flatten)]` and newtype variants of tagged enums render as
/// `allOf: [A, {own fields}]`. When A is closed (`additionalProperties: false`, from
/// `deny_unknown_fields`) no object satisfies both branches, and generated clients
/// reject such members of a union. Every `allOf` of objects becomes the one object it
/// means: the properties and `required` of every branch, closed if a branch was.
fn merge_flattened_objects(api: &mut utoipa::openapi::OpenApi) {
    // The document is the code's own: failing to read it back is a bug, caught by the
    // tests (every one builds the document).
    let mut doc = serde_json::to_value(&*api).expect("the OpenAPI document serializes");
    let schemas = doc["components"]["schemas"].clone();
    merge_all_of(&mut doc, &schemas);
    *api = serde_json::from_value(doc)
        .unwrap_or_else(|e| panic!("the merged OpenAPI document reads back: {e}"));
}

fn merge_all_of(node: &mut serde_json::Value, schemas: &serde_json::Value) {
    use serde_json::Value;
    match node {
        Value::Object(map) => {
            for value in map.values_mut() {
                merge_all_of(value, schemas);
            }
            let Some(Value::Array(parts)) = map.get("allOf") else {
                return;
            };
            let resolved: Option<Vec<Value>> = parts
                .iter()
                .map(|p| match p["$ref"].as_str() {
                    Some(r) => {
                        let mut s = schemas[r.trim_start_matches("#/components/schemas/")].clone();
                        merge_all_of(&mut s, schemas);
                        Some(s)
                    }
                    None => Some(p.clone()),
                })
                .filter(|p| p.as_ref().is_some_and(|p| p["type"] == "object"))
                .collect::<Option<Vec<_>>>()
                .filter(|v| v.len() == parts.len());
            let Some(resolved) = resolved else {
                return;
            };
            let closed = resolved.iter().any(|p| p["additionalProperties"] == false);
            let mut properties = serde_json::Map::new();
            let mut required: Vec<Value> = Vec::new();
            for part in &resolved {
                if let Some(p) = part["properties"].as_object() {
                    properties.extend(p.clone());
                }
                for r in part["required"].as_array().into_iter().flatten() {
                    if !required.contains(r) {
                        required.push(r.clone());
                    }
                }
            }
            map.remove("allOf");
            map.insert("type".into(), "object".into());
            map.insert("properties".into(), Value::Object(properties));
            if !required.is_empty() {
                map.insert("required".into(), Value::Array(required));
            }
            if closed {
                map.insert("additionalProperties".into(), false.into());
            }
        }
        Value::Array(items) => {
            for item in items {
                merge_all_of(item, schemas);
            }
        }
        _ => {}
    }
}

/// The errors every operation can give, declared where the router adds them (a
/// `#[openapi(modifiers)]` would run before the routes exist): under `/v1`, the key
/// (`security` on the operation itself, which generated clients read, and 401); 400
/// where there is a parameter or a body (a query or path that does not parse); 408, 413
/// and 415 where there is a body; 507 on every write (a full disk); 414, 431 and 503
/// everywhere (the request's head is read with limits, the server sheds load beyond its
/// limits).
fn declare_common_errors(api: &mut utoipa::openapi::OpenApi) {
    use utoipa::openapi::security::SecurityRequirement;
    use utoipa::openapi::{Ref, RefOr};

    let components = api.components.get_or_insert_with(Default::default);
    for (name, status, what) in COMMON_ERRORS {
        components.responses.insert(
            (*name).to_owned(),
            RefOr::T(
                utoipa::openapi::ResponseBuilder::new()
                    .description(*what)
                    .content(
                        "application/problem+json",
                        utoipa::openapi::ContentBuilder::new()
                            .schema(Some(Ref::from_schema_name("Problem")))
                            .build(),
                    )
                    .build(),
            ),
        );
        let _ = status;
    }
    for (path, item) in api.paths.paths.iter_mut() {
        let secured = path.starts_with("/v1");
        let operations = [
            (item.get.as_mut(), false),
            (item.put.as_mut(), true),
            (item.post.as_mut(), true),
            (item.delete.as_mut(), true),
            (item.patch.as_mut(), true),
        ];
        for (op, writes) in operations
            .into_iter()
            .filter_map(|(op, writes)| Some((op?, writes)))
        {
            let responses = &mut op.responses.responses;
            let mut add = |code: &str, name: &str| {
                responses
                    .entry(code.to_owned())
                    .or_insert_with(|| RefOr::Ref(Ref::from_response_name(name)));
            };
            if secured {
                add("401", "Unauthorized");
                op.security = Some(vec![SecurityRequirement::new(
                    "api_key",
                    Vec::<String>::new(),
                )]);
            }
            let has_params = op.parameters.as_ref().is_some_and(|p| !p.is_empty());
            if has_params || op.request_body.is_some() {
                add("400", "BadRequest");
            }
            if let Some(body) = &op.request_body {
                add("408", "RequestTimeout");
                add("413", "PayloadTooLarge");
                if body.content.contains_key("application/json") {
                    add("415", "UnsupportedMediaType");
                }
            }
            if writes && secured {
                add("507", "InsufficientStorage");
            }
            add("414", "UriTooLong");
            add("431", "HeadersTooLarge");
            add("503", "Overloaded");
        }
    }
}

/// The shared error responses: name, status, description.
const COMMON_ERRORS: &[(&str, u16, &str)] = &[
    ("BadRequest", 400, "A parameter, the path or the body is malformed or out of range; the problem names it"),
    ("Unauthorized", 401, "No API key, or an unknown, revoked or expired one"),
    ("RequestTimeout", 408, "The body arrived slower than `--min-upload-rate-kib-s` (uploads) or the request took longer than `--request-timeout-s`"),
    ("PayloadTooLarge", 413, "The body is larger than the server accepts (2 MB for JSON, `--upload-limit-mib` for uploads)"),
    ("UriTooLong", 414, "The path and query are longer than 8 KiB"),
    ("HeadersTooLarge", 431, "The request's headers are more than 100 fields or 64 KiB"),
    ("UnsupportedMediaType", 415, "The body is not `application/json`"),
    ("Overloaded", 503, "The server is at its limit of requests, uploads or queued jobs, or your address at its limit of open connections (`--max-connections-per-ip`); retry after `Retry-After` seconds"),
    ("InsufficientStorage", 507, "The database's disk is full: nothing of the request was stored; retry after `Retry-After` seconds, once space is freed"),
];
