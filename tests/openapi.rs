//! The committed OpenAPI document is the one the code generates, and it documents every
//! operation: a summary, every parameter described, errors as problem documents.

use quakedrive::service::openapi::document_json;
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
            assert!(
                responses.keys().any(|k| k.starts_with('2')),
                "{at}: no success"
            );
            for (code, r) in responses {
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
            // Everything under /v1 needs a key; operations endpoints do not.
            let open = op["security"].as_array().is_some_and(|s| {
                s.iter()
                    .all(|x| x.as_object().is_some_and(|o| o.is_empty()))
            });
            assert_eq!(open, !path.starts_with("/v1"), "{at}: security");
        }
    }
    assert!(operations >= 23, "{operations} operations");
    assert!(doc["components"]["securitySchemes"]["api_key"]["scheme"] == "bearer");
}
