//! The committed OpenAPI document is the one the code generates, and it documents every
//! operation: a summary, every parameter described, errors as problem documents.

use quakedrive::service::api::document_json;
use serde_json::Value;

const COMMITTED: &str = include_str!("../openapi/openapi.json");

#[test]
fn the_committed_document_is_the_generated_one() {
    let generated = document_json();
    if generated != COMMITTED {
        let line = generated
            .lines()
            .zip(COMMITTED.lines())
            .position(|(a, b)| a != b)
            .map_or_else(|| "the end".to_owned(), |i| format!("line {}", i + 1));
        panic!(
            "openapi/openapi.json differs from the code's document (first at {line}); \
             regenerate it with `cargo run --release -- openapi > openapi/openapi.json`"
        );
    }
}

#[test]
fn every_operation_is_documented() {
    let doc: Value = serde_json::from_str(COMMITTED).unwrap();
    assert_eq!(doc["openapi"], "3.1.0");
    let paths = doc["paths"].as_object().unwrap();
    assert!(paths.len() >= 18, "{} paths", paths.len());
    let mut operations = 0;
    for (path, item) in paths {
        for (method, op) in item.as_object().unwrap() {
            operations += 1;
            let at = format!("{} {path}", method.to_uppercase());
            let text = op["summary"].as_str().or(op["description"].as_str());
            assert!(text.is_some_and(|t| !t.is_empty()), "{at}: no summary");
            assert!(
                op["tags"].as_array().is_some_and(|t| !t.is_empty()),
                "{at}: no tag"
            );
            for p in op["parameters"].as_array().into_iter().flatten() {
                assert!(
                    p["description"].as_str().is_some_and(|d| !d.is_empty()),
                    "{at}: parameter {} undescribed",
                    p["name"]
                );
            }
            let responses = op["responses"].as_object().unwrap();
            let resolve = |r: &Value| -> Value {
                match r["$ref"].as_str() {
                    Some(name) => doc["components"]["responses"]
                        [name.trim_start_matches("#/components/responses/")]
                    .clone(),
                    None => r.clone(),
                }
            };
            assert!(
                responses.keys().any(|k| k.starts_with('2')),
                "{at}: no success"
            );
            for (code, r) in responses {
                let r = &resolve(r);
                assert!(
                    r["description"].as_str().is_some_and(|d| !d.is_empty()),
                    "{at} {code}"
                );
                // Errors are problem documents (readiness answers its own JSON).
                if (code.starts_with('4') || code.starts_with('5')) && path != "/readyz" {
                    assert!(
                        r["content"]["application/problem+json"]["schema"]["$ref"]
                            == "#/components/schemas/Problem",
                        "{at} {code}: not a problem document"
                    );
                }
            }
            // Everything under /v1 needs a key, said on the operation itself (generated
            // clients read only that) with its 401; operations endpoints do not.
            let open = op["security"].as_array().is_some_and(|s| {
                s.iter()
                    .all(|x| x.as_object().is_some_and(|o| o.is_empty()))
            });
            assert_eq!(open, !path.starts_with("/v1"), "{at}: security");
            if path.starts_with("/v1") {
                assert!(op["security"][0]["api_key"].is_array(), "{at}: security");
                assert!(responses.contains_key("401"), "{at}: no 401");
            }
            assert!(responses.contains_key("503"), "{at}: no 503");
            // Every answer is typed: no bare object or untyped JSON, every media type
            // declared with a schema.
            for (code, r) in responses {
                let r = resolve(r);
                for (media, content) in r["content"].as_object().into_iter().flatten() {
                    let schema = &content["schema"];
                    assert!(
                        !schema.is_null()
                            && schema != &serde_json::json!({"type": "object"})
                            && schema != &serde_json::json!({}),
                        "{at} {code} {media}: untyped"
                    );
                    if media.contains("json") && !media.contains("ndjson") {
                        assert_ne!(
                            schema["type"], "string",
                            "{at} {code} {media}: a string as JSON"
                        );
                    }
                }
            }
            // Uploads: raw files are binary, multipart forms objects of binary parts;
            // one media type per operation (see src/service/http/forms.rs).
            if let Some(body) = op["requestBody"]["content"].as_object() {
                assert_eq!(body.len(), 1, "{at}: one request media type");
                let (media, content) = body.iter().next().unwrap();
                let schema = resolve_schema(&doc, &content["schema"]);
                match media.as_str() {
                    "application/json" => {}
                    "application/octet-stream" => {
                        assert_eq!(schema["format"], "binary", "{at}: raw body not binary")
                    }
                    "multipart/form-data" => {
                        assert_eq!(schema["type"], "object", "{at}: multipart not an object");
                        assert_eq!(schema["additionalProperties"], false, "{at}: open form");
                        for (part, p) in schema["properties"].as_object().unwrap() {
                            let p = resolve_schema(
                                &doc,
                                &p["items"]
                                    .as_object()
                                    .map_or(p.clone(), |_| p["items"].clone()),
                            );
                            assert_eq!(p["format"], "binary", "{at}: part {part} not a file");
                        }
                    }
                    other => panic!("{at}: request media type {other}"),
                }
            }
        }
    }
    assert!(operations >= 23, "{operations} operations");
    assert!(doc["components"]["securitySchemes"]["api_key"]["scheme"] == "bearer");
}

/// A schema with its `$ref` followed (one level).
fn resolve_schema(doc: &Value, schema: &Value) -> Value {
    match schema["$ref"].as_str() {
        Some(r) => {
            doc["components"]["schemas"][r.trim_start_matches("#/components/schemas/")].clone()
        }
        None => schema.clone(),
    }
}

/// The document's component schemas as a JSON Schema 2020-12 document that validates
/// `schema` (a `$ref` or an inline schema of the document).
fn validator_for(doc: &Value, schema: &Value) -> jsonschema::Validator {
    let text = serde_json::to_string(schema)
        .unwrap()
        .replace("#/components/schemas/", "#/$defs/");
    let mut root: Value = serde_json::from_str(&text).unwrap();
    let defs = serde_json::to_string(&doc["components"]["schemas"])
        .unwrap()
        .replace("#/components/schemas/", "#/$defs/");
    let root_object = match root.as_object_mut() {
        Some(o) => o,
        None => unreachable!("a schema is an object"),
    };
    root_object.insert("$defs".into(), serde_json::from_str(&defs).unwrap());
    root_object.insert(
        "$schema".into(),
        Value::from("https://json-schema.org/draft/2020-12/schema"),
    );
    jsonschema::validator_for(&root).unwrap_or_else(|e| panic!("{schema}: {e}"))
}

#[test]
fn every_example_validates_against_its_schema() {
    let doc: Value = serde_json::from_str(COMMITTED).unwrap();
    let mut checked = 0;
    let mut failures = Vec::new();
    let mut check = |at: String, schema: &Value, example: &Value| {
        let validator = validator_for(&doc, schema);
        let errors: Vec<String> = validator
            .iter_errors(example)
            .map(|e| format!("{} at {}", e, e.instance_path))
            .collect();
        if !errors.is_empty() {
            failures.push(format!("{at}: {}", errors.join("; ")));
        }
        checked += 1;
    };
    // Examples on the component schemas.
    for (name, schema) in doc["components"]["schemas"].as_object().unwrap() {
        if let Some(example) = schema.get("example") {
            check(
                format!("schema {name}"),
                &serde_json::json!({"$ref": format!("#/components/schemas/{name}")}),
                example,
            );
        }
    }
    // Examples on parameters, request bodies and responses (JSON media types; a text
    // example of a string schema is a string).
    for (path, item) in doc["paths"].as_object().unwrap() {
        for (method, op) in item.as_object().unwrap() {
            let at = format!("{} {path}", method.to_uppercase());
            for p in op["parameters"].as_array().into_iter().flatten() {
                if let Some(example) = p.get("example") {
                    check(
                        format!("{at} parameter {}", p["name"]),
                        &p["schema"],
                        example,
                    );
                }
            }
            let mut contents = vec![("request".to_owned(), &op["requestBody"]["content"])];
            for (code, r) in op["responses"].as_object().unwrap() {
                contents.push((code.clone(), &r["content"]));
            }
            for (what, content) in contents {
                for (media, c) in content.as_object().into_iter().flatten() {
                    if let Some(example) = c.get("example") {
                        check(format!("{at} {what} {media}"), &c["schema"], example);
                    }
                }
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {checked} examples do not validate:\n{}",
        failures.len(),
        failures.join("\n")
    );
    assert!(checked >= 20, "only {checked} examples");
}

/// Indices and counts bounded by what they index (a field of the study, a node of the
/// deck), and the sweep values whose meaning is the sweep's: none has a range of its
/// own; the server checks each against its context and names it (tests/bounds.rs).
const CONTEXT_BOUNDED: &[&str] = &[
    "VehicleRun.origin_node",
    "ExplicitRun.field",
    "Sweep.fields",
    "Origins.nodes",
    "StudyHistory.runs",
    "Values",
    "Values.from",
    "Values.to",
    "Values.step",
];

/// Every number a request carries: `Schema.property` with its schema, through `$ref`s,
/// arrays and `oneOf`s (each schema walked once).
fn request_numbers(doc: &Value) -> Vec<(String, Value)> {
    fn walk(
        doc: &Value,
        node: &Value,
        at: &str,
        seen: &mut std::collections::BTreeSet<String>,
        out: &mut Vec<(String, Value)>,
    ) {
        if let Some(r) = node["$ref"].as_str() {
            let name = r.trim_start_matches("#/components/schemas/");
            if seen.insert(name.to_owned()) {
                walk(doc, &doc["components"]["schemas"][name], name, seen, out);
            }
            return;
        }
        let numeric = |t: &Value| t == "number" || t == "integer";
        let is_number = match &node["type"] {
            Value::Array(t) => t.iter().any(numeric),
            t => numeric(t),
        };
        if is_number {
            out.push((at.to_owned(), node.clone()));
        }
        if let Some(items) = node.get("items") {
            walk(doc, items, at, seen, out);
        }
        for (key, p) in node["properties"].as_object().into_iter().flatten() {
            let owner = at.split('.').next().unwrap_or(at);
            walk(doc, p, &format!("{owner}.{key}"), seen, out);
        }
        for key in ["oneOf", "anyOf", "allOf"] {
            for branch in node[key].as_array().into_iter().flatten() {
                walk(doc, branch, at, seen, out);
            }
        }
    }
    let mut seen = std::collections::BTreeSet::new();
    let mut out = Vec::new();
    for item in doc["paths"].as_object().unwrap().values() {
        for op in item.as_object().unwrap().values() {
            for content in op["requestBody"]["content"]
                .as_object()
                .into_iter()
                .flatten()
            {
                walk(doc, &content.1["schema"], "body", &mut seen, &mut out);
            }
        }
    }
    out
}

#[test]
fn every_number_of_every_request_states_its_range() {
    let doc: Value = serde_json::from_str(COMMITTED).unwrap();
    let numbers = request_numbers(&doc);
    assert!(numbers.len() > 120, "{} numbers found", numbers.len());
    let mut unbounded = Vec::new();
    for (at, schema) in &numbers {
        let low = schema.get("minimum").or(schema.get("exclusiveMinimum"));
        let high = schema.get("maximum").or(schema.get("exclusiveMaximum"));
        if CONTEXT_BOUNDED.contains(&at.as_str()) {
            continue;
        }
        match (low, high) {
            (Some(l), Some(h)) if l.as_f64() < h.as_f64() => {}
            _ => unbounded.push(at.clone()),
        }
    }
    assert!(
        unbounded.is_empty(),
        "no range stated (add it to quakedrive::bounds::SCHEMA_RANGES): {unbounded:?}"
    );
    for (path, item) in doc["paths"].as_object().unwrap() {
        for (method, op) in item.as_object().unwrap() {
            for p in op["parameters"].as_array().into_iter().flatten() {
                let s = &p["schema"];
                let numeric = s["type"] == "number"
                    || s["type"] == "integer"
                    || s["type"]
                        .as_array()
                        .is_some_and(|t| t.iter().any(|t| t == "number" || t == "integer"));
                // `after` is a cursor: any index.
                if p["in"] == "query" && numeric && p["name"] != "after" {
                    assert!(
                        s.get("minimum").is_some() && s.get("maximum").is_some(),
                        "{method} {path}: query {} states no range",
                        p["name"]
                    );
                }
            }
        }
    }
}
