//! The embedded default: on start, when the database does not hold it yet, the example
//! viaduct of [`crate::example::viaduct`] (a synthetic record, the viaduct the built-in
//! FE model builds, its modal model and its deck response) is stored under fixed ids for
//! the development tenant `anonymous`, where it can be read and reused like any upload.
//! Jobs of every tenant run on it as the field `"viaduct"`.

use serde_json::json;

use super::Store;
use crate::example::viaduct::{build_example, record_spec, viaduct_spec};
use crate::modal::ModalOptions;
use crate::service::http::bridge_models::stored_response;
use crate::service::http::uploads::deck_axes_measures;

/// The default's record.
pub const GROUND_MOTION_ID: &str = "example-viaduct-record";
/// The default's bridge (its node table).
pub const BRIDGE_ID: &str = "example-viaduct";
/// The default's modal model.
pub const BRIDGE_MODEL_ID: &str = "example-viaduct-modes";
/// The default's deck response to its record.
pub const BRIDGE_RESPONSE_ID: &str = "example-viaduct-response";
/// Whose rows they are.
const TENANT: &str = crate::service::http::auth::ANONYMOUS;
const NAME: &str = "example viaduct";

async fn exists(store: &Store, table: &str, id: &str) -> Result<bool, String> {
    sqlx::query_scalar::<_, i64>(&format!("SELECT COUNT(*) FROM {table} WHERE id = $1"))
        .bind(id)
        .fetch_one(store.pool())
        .await
        .map(|n| n > 0)
        .map_err(|e| e.to_string())
}

/// An insert that failed because another process stored the same row first is done.
async fn settled<T>(
    store: &Store,
    table: &str,
    id: &str,
    inserted: Result<T, sqlx::Error>,
) -> Result<(), String> {
    match inserted {
        Ok(_) => Ok(()),
        Err(e) if exists(store, table, id).await? => {
            tracing::debug!(error = %e, table, id, "another process stored the embedded default first");
            Ok(())
        }
        Err(e) => Err(format!("storing {id} in {table}: {e}")),
    }
}

/// Stores whatever part of the default is missing; true when something was stored.
///
/// # Errors
///
/// A store error (the service runs on without the default; jobs naming it then fail
/// with a message saying so).
pub async fn ensure(store: &Store) -> Result<bool, String> {
    if exists(store, "bridge_responses", BRIDGE_RESPONSE_ID).await? {
        ensure_in_service(store).await?;
        return Ok(false);
    }
    let started = std::time::Instant::now();
    let (example, measures, deck, response_source) = tokio::task::spawn_blocking(|| {
        let example = build_example()?;
        let measures =
            serde_json::to_value(deck_axes_measures(&example.ground)).map_err(|e| e.to_string())?;
        let (deck, source) = stored_response(
            &example.deck,
            &example.ground,
            BRIDGE_MODEL_ID,
            "example viaduct (modal)",
            &ModalOptions::default(),
        )?;
        Ok::<_, String>((example, measures, deck, source))
    })
    .await
    .map_err(|e| e.to_string())??;
    if !exists(store, "ground_motions", GROUND_MOTION_ID).await? {
        let source = json!({"synthetic": record_spec(), "notes": example.ground_notes, "embedded_default": true});
        let inserted = store
            .insert_ground_motion(
                GROUND_MOTION_ID.to_owned(),
                TENANT,
                "example viaduct record (synthetic)",
                &example.ground,
                &source,
                &measures,
            )
            .await;
        settled(store, "ground_motions", GROUND_MOTION_ID, inserted).await?;
    }
    let model = &example.viaduct.model;
    if !exists(store, "bridges", BRIDGE_ID).await? {
        let table = crate::input::bridge::write_node_table(&model.nodes);
        let inserted = store
            .insert_bridge(
                BRIDGE_ID.to_owned(),
                TENANT,
                NAME,
                ("example-viaduct.nodes", &table),
                &model.nodes,
            )
            .await;
        settled(store, "bridges", BRIDGE_ID, inserted).await?;
    }
    if !exists(store, "bridge_models", BRIDGE_MODEL_ID).await? {
        let inserted = store
            .insert_bridge_model(BRIDGE_MODEL_ID.to_owned(), TENANT, NAME, BRIDGE_ID, model)
            .await;
        settled(store, "bridge_models", BRIDGE_MODEL_ID, inserted).await?;
    }
    let mut source = response_source;
    source["viaduct"] = json!({"spec": viaduct_spec(), "report": example.viaduct.report});
    let inserted = store
        .insert_bridge_response(
            BRIDGE_RESPONSE_ID.to_owned(),
            TENANT,
            "example viaduct response",
            (GROUND_MOTION_ID, Some(BRIDGE_ID)),
            &deck,
            &source,
        )
        .await;
    settled(store, "bridge_responses", BRIDGE_RESPONSE_ID, inserted).await?;
    ensure_in_service(store).await?;
    tracing::info!(
        elapsed_ms = started.elapsed().as_millis() as u64,
        modes = model.modes.len(),
        "stored the embedded default: field \"viaduct\" ({BRIDGE_RESPONSE_ID} under {GROUND_MOTION_ID})"
    );
    Ok(true)
}

/// The viaduct's supports: abutments A1 and A2 at its ends, piers P1, P2 ... between.
pub fn viaduct_supports() -> Vec<crate::operations::Support> {
    let spans = viaduct_spec().spans_m;
    let mut chainage = 0.0;
    let mut out = vec![crate::operations::Support {
        name: "A1".into(),
        chainage_m: 0.0,
    }];
    for (i, span) in spans.iter().enumerate() {
        chainage += span;
        out.push(crate::operations::Support {
            name: if i + 1 == spans.len() {
                "A2".into()
            } else {
                format!("P{}", i + 1)
            },
            chainage_m: chainage,
        });
    }
    out
}

/// The viaduct is in service from the first start (a set-up changed or taken out of
/// service later stays as it is).
async fn ensure_in_service(store: &Store) -> Result<(), String> {
    let found =
        sqlx::query_scalar::<_, i64>("SELECT COUNT(*) FROM bridge_service WHERE bridge_id = $1")
            .bind(BRIDGE_ID)
            .fetch_one(store.pool())
            .await
            .map_err(|e| e.to_string())?;
    if found > 0 {
        return Ok(());
    }
    let info = super::operations::ServiceInfo {
        bridge: BRIDGE_ID.to_owned(),
        bridge_model: BRIDGE_MODEL_ID.to_owned(),
        supports: viaduct_supports(),
        station: None,
        lane_width_m: crate::study::spec::DEFAULT_LANE_WIDTH_M,
        in_service: true,
        updated_at: super::now_rfc3339(),
    };
    store
        .put_in_service(TENANT, &info)
        .await
        .map_err(|e| format!("putting the embedded viaduct in service: {e}"))
}
