//! An earthquake event: one shard per bridge in service, each computing the bridge's deck
//! response from its modal model, running its traffic snapshot and applying the policy;
//! when the last bridge is done, the outcome (each bridge's advice, the feed entry and
//! its webhook deliveries) is recorded in one transaction.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::operations::{
    assess, BridgeCase, Policy, PolicySpec, Reason, RecordIntensity, SectionRisk, Support,
    TrafficRun, VehicleRisk,
};
use crate::service::jobs::queue::Claim;
use crate::service::jobs::worker::{Outcome, Shared};
use crate::sim::{Measures, Origin, Scenario, SolverOptions};
use crate::study::{Curve, ExplicitRun, PaperStudy};

/// An event as queued: everything fixed when it was posted (the policy, each bridge's
/// set-up, record and traffic snapshot), so that it assesses what was in force then.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EventJob {
    /// Whose event.
    pub tenant: String,
    /// When the earthquake happened (RFC 3339).
    pub origin_time: String,
    /// The station that recorded it.
    pub station: Option<String>,
    /// When it was posted.
    pub posted_at: String,
    /// Its records (stored ground motions).
    pub ground_motions: Vec<String>,
    /// The policy in force when it was posted.
    pub policy: PolicySpec,
    /// What the runs measure (`window`: each ends with its summary window).
    pub measures: Measures,
    /// The paper's sweeps run on each bridge beside its traffic (none by default).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sweeps: Option<PaperStudy>,
    /// The bridges, one shard each.
    pub bridges: Vec<EventBridge>,
}

/// One bridge of an event.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct EventBridge {
    /// The bridge.
    pub bridge: String,
    /// Its name.
    pub name: String,
    /// Its modal model.
    pub bridge_model: String,
    /// Its supports.
    pub supports: Vec<Support>,
    /// Its lane width [m].
    pub lane_width_m: f64,
    /// Its station.
    pub station: Option<String>,
    /// The record it is assessed with, and why that one.
    pub record: RecordChoice,
    /// The traffic snapshot in force, if any.
    pub traffic: Option<TrafficRef>,
}

/// Which record applies to a bridge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct RecordChoice {
    /// The ground motion.
    pub ground_motion: String,
    /// Its station (from the file, or the event's).
    pub station: Option<String>,
    /// `station` (recorded at the bridge's station), `strongest` (the bridge's station
    /// did not record it: the record of the largest JMA intensity) or `only`.
    pub why: String,
    /// Its measures.
    pub measures: RecordIntensity,
    /// Its JMA intensity class (`5-`, `6+` ...).
    pub jma_class: Option<String>,
}

/// The traffic snapshot an event used.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, utoipa::ToSchema)]
pub struct TrafficRef {
    /// The snapshot's id.
    pub snapshot: String,
    /// When it was taken.
    pub taken_at: String,
    /// Its age when the event was posted [s].
    pub age_s: f64,
    /// Whether it was older than the policy's `traffic_max_age_s` (it is still used).
    pub stale: bool,
    /// Vehicles in it.
    pub vehicles: i64,
}

/// The traffic snapshot as stored: the vehicles as given, and resolved.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct StoredTraffic {
    /// The vehicles as given (labels, classes as named).
    pub vehicles: Vec<ExplicitRun>,
    /// The same with stored vehicles' parameters in place of their names.
    pub resolved: Vec<ExplicitRun>,
}

/// A bridge's outcome, as stored and answered.
#[derive(Debug, Clone, Serialize, Deserialize, utoipa::ToSchema)]
pub struct BridgeOutcome {
    /// The bridge.
    pub bridge: String,
    /// Its name.
    pub name: String,
    /// `assessed`, or `failed` (then `error` says why and there is no advice).
    pub state: String,
    /// Why it could not be assessed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
    /// The advice level.
    pub level: Option<String>,
    /// What the level means (the policy's `actions`).
    pub action: Option<String>,
    /// The rules that fired, most severe first, with values and thresholds.
    pub reasons: Vec<Reason>,
    /// Warnings (a stale or missing traffic snapshot, a record from another station).
    pub notes: Vec<String>,
    /// The record it was assessed with and its measures.
    pub record: RecordChoice,
    /// The traffic snapshot used.
    pub traffic: Option<TrafficRef>,
    /// Risk per section, in chainage order.
    pub sections: Vec<SectionRisk>,
    /// Vehicles on the deck in the summary window, by risk (smallest margin first).
    pub vehicles: Vec<VehicleRisk>,
    /// Labels of the vehicles that were not on the deck in the window.
    pub off_deck: Vec<String>,
    /// The paper's sweeps on this bridge under the event's record, when the event asked
    /// for them (`sweeps`): the curves against speed, then origin, each point a run's
    /// measures (as a study's `curves`). Only in `GET /v1/events/{id}/bridges/{bridge}`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sweeps: Vec<Curve>,
    /// Deck response and runs [s].
    pub timings: crate::operations::assess::AssessTimings,
}

impl EventBridge {
    fn outcome(&self, state: &str) -> BridgeOutcome {
        BridgeOutcome {
            bridge: self.bridge.clone(),
            name: self.name.clone(),
            state: state.to_owned(),
            error: None,
            level: None,
            action: None,
            reasons: Vec::new(),
            notes: Vec::new(),
            record: self.record.clone(),
            traffic: self.traffic.clone(),
            sections: Vec::new(),
            vehicles: Vec::new(),
            off_deck: Vec::new(),
            sweeps: Vec::new(),
            timings: Default::default(),
        }
    }
}

/// The runs of a traffic snapshot on a bridge.
pub fn traffic_runs(traffic: &StoredTraffic, measures: Measures) -> Vec<TrafficRun> {
    traffic
        .resolved
        .iter()
        .zip(&traffic.vehicles)
        .filter_map(|(run, given)| {
            let vehicle = run.vehicle.params().ok()?;
            let mut s = Scenario::new(vehicle, Origin::ChainageM(run.chainage_m), run.speed_m_s);
            s.travel = run.travel;
            s.lane_offset_m = run.lane_offset_m;
            // Vehicles off the bridge in their window are only listed: a run that left
            // the deck before its window opened can end there (the same answer, sooner).
            s.measures = match measures {
                Measures::Window => Measures::WindowOnDeck,
                other => other,
            };
            Some(TrafficRun {
                label: given.label.clone().unwrap_or_default(),
                class: match &given.vehicle {
                    crate::study::VehicleSpec::Preset(name) => name.clone(),
                    crate::study::VehicleSpec::Custom(p) => p.name.clone(),
                },
                scenario: s,
            })
        })
        .collect()
}

/// Runs a claimed shard: its bridge's assessment, stored as run `i` of the job.
pub(crate) async fn run(shared: &Arc<Shared>, claim: &Claim, stop: &Arc<AtomicBool>) -> Outcome {
    let job: EventJob = match serde_json::from_str(&claim.job.request) {
        Ok(j) => j,
        Err(e) => return Outcome::Failed(format!("stored request unreadable: {e}")),
    };
    let done = match shared
        .store
        .stored_runs(&claim.job.id, claim.runs.clone())
        .await
    {
        Ok(d) => d,
        Err(e) => return Outcome::Retry(format!("store: {e}")),
    };
    for i in claim.runs.clone() {
        if done.contains(&(i as i64)) {
            continue;
        }
        if stop.load(Ordering::SeqCst) {
            return Outcome::Stopped;
        }
        let Some(bridge) = job.bridges.get(i) else {
            return Outcome::Failed(format!("bridge {i} is not in the event"));
        };
        let outcome = match assess_bridge(shared, &job, bridge, stop).await {
            Ok(o) => o,
            Err(Transient(e)) => return Outcome::Retry(e),
        };
        if stop.load(Ordering::SeqCst) {
            return Outcome::Stopped;
        }
        let text = serde_json::to_string(&outcome).unwrap_or_default();
        if let Err(e) = shared.store.put_run(&claim.job.id, i, &text, None).await {
            return Outcome::Retry(format!("store: {e}"));
        }
    }
    Outcome::Done
}

/// A failure worth another attempt (the store).
struct Transient(String);

impl From<sqlx::Error> for Transient {
    fn from(e: sqlx::Error) -> Self {
        Transient(format!("store: {e}"))
    }
}

/// One bridge's outcome; what cannot be assessed (a deleted model, a failing run) is a
/// `failed` outcome, not a failed event: the other bridges' advice still counts.
async fn assess_bridge(
    shared: &Arc<Shared>,
    job: &EventJob,
    bridge: &EventBridge,
    stop: &Arc<AtomicBool>,
) -> Result<BridgeOutcome, Transient> {
    let failed = |error: String| {
        let mut o = bridge.outcome("failed");
        o.error = Some(error);
        Ok(o)
    };
    let Some((_, model)) = shared
        .store
        .bridge_model(&job.tenant, &bridge.bridge_model)
        .await?
    else {
        return failed(format!(
            "its bridge model {} was deleted",
            bridge.bridge_model
        ));
    };
    let Some(ground) = shared
        .store
        .ground_motion_series(&bridge.record.ground_motion)
        .await?
    else {
        return failed(format!(
            "its record {} was deleted",
            bridge.record.ground_motion
        ));
    };
    let traffic: Option<StoredTraffic> = match &bridge.traffic {
        None => None,
        Some(t) => match shared.store.traffic(&t.snapshot).await? {
            Some(row) => serde_json::from_str(&row.snapshot).ok(),
            None => return failed(format!("its traffic snapshot {} was deleted", t.snapshot)),
        },
    };
    let runs = traffic
        .as_ref()
        .map(|t| traffic_runs(t, job.measures))
        .unwrap_or_default();
    let policy = match Policy::new(job.policy.clone()) {
        Ok(p) => p,
        Err(e) => return failed(format!("policy: {e}")),
    };
    let (supports, lane_width_m) = (bridge.supports.clone(), bridge.lane_width_m);
    let level = shared.solver.simd();
    let sweeps = job.sweeps;
    let stop_runs = stop.clone();
    let assessed = shared
        .solver
        .run(move || {
            let case = BridgeCase {
                model: &model,
                supports: &supports,
                lane_width_m,
                traffic: &runs,
                sweeps,
            };
            assess(&case, &ground, &SolverOptions::default(), level, &stop_runs)
        })
        .await;
    let mut assessed = match assessed {
        Some(Ok(a)) => a,
        Some(Err(e)) => return failed(e),
        None => return failed("the assessment panicked (a bug: the log has the cause)".into()),
    };
    let advice = assessed.advise(&policy, &bridge.record.measures);
    let mut out = bridge.outcome("assessed");
    out.level = Some(policy.level_name(advice.level).to_owned());
    out.action = policy.action(advice.level).map(str::to_owned);
    out.reasons = advice.reasons;
    match &bridge.traffic {
        None => out.notes.push(
            "no traffic snapshot: the advice rests on the record's measures alone (PUT /v1/bridges/{id}/traffic)".into(),
        ),
        Some(t) if t.stale => out.notes.push(format!(
            "the traffic snapshot was {:.0} s old when the event was posted (the policy's traffic_max_age_s is {:.0} s): vehicles may have moved",
            t.age_s, policy.spec.traffic_max_age_s
        )),
        Some(_) => {}
    }
    if bridge.record.why == "strongest" {
        out.notes.push(format!(
            "no record of the event is from this bridge's station {}: assessed with the strongest record ({})",
            bridge.station.as_deref().unwrap_or("?"),
            bridge.record.ground_motion
        ));
    }
    out.notes.extend(assessed.notes);
    out.sections = assessed.sections;
    out.vehicles = assessed.ranked;
    out.off_deck = assessed.off_deck;
    out.sweeps = assessed.sweeps;
    out.timings = assessed.timings;
    Ok(out)
}

/// The vehicles a delivery lists per bridge: all beyond their lane or lifted off, and at
/// least the ten of smallest margin, at most 100 (the full ranking is at
/// `GET /v1/events/{id}/bridges/{bridge}`).
pub const DELIVERED_VEHICLES: (usize, usize) = (10, 100);

/// Records an ended event's outcome (advice, feed entry, deliveries); idempotent. Called
/// when its last shard ends, and by the sweeper for any the process did not get to.
pub async fn record_outcome(shared: &Shared, job_id: &str) -> Result<(), sqlx::Error> {
    let Some(job) = shared.store.job(job_id).await? else {
        return Ok(());
    };
    let Ok(request) = serde_json::from_str::<EventJob>(&job.request) else {
        return Ok(());
    };
    let outcomes: Vec<BridgeOutcome> = shared
        .store
        .runs(job_id)
        .await?
        .iter()
        .filter_map(|s| serde_json::from_str(s).ok())
        .collect();
    let (kind, payload) = delivery_payload(&job, &request, &outcomes);
    let advice: Vec<(String, String, String)> = outcomes
        .iter()
        .filter_map(|o| {
            let level = o.level.clone()?;
            Some((
                o.bridge.clone(),
                level,
                serde_json::to_string(o).unwrap_or_default(),
            ))
        })
        .collect();
    let now = shared.store.clock_ms().await?;
    let wrote = shared
        .store
        .record_event_outcome(
            &request.tenant,
            job_id,
            &request.origin_time,
            &advice,
            kind,
            &payload,
            now,
        )
        .await?;
    if wrote {
        shared.webhook_wake.notify_one();
        let _ = shared.changes.send(job_id.to_owned());
        tracing::info!(event = %job_id, kind, bridges = outcomes.len(), "event outcome recorded");
    }
    Ok(())
}

/// The feed entry of an ended event: `event.assessed` or `event.failed`, with the bytes
/// every delivery sends (`{type, timestamp, data}`, as the specification suggests).
fn delivery_payload(
    job: &crate::service::store::Job,
    request: &EventJob,
    outcomes: &[BridgeOutcome],
) -> (&'static str, String) {
    let kind = if job.state == crate::service::store::JobState::Succeeded {
        "event.assessed"
    } else {
        "event.failed"
    };
    let bridges: Vec<serde_json::Value> = outcomes
        .iter()
        .map(|o| {
            let at_risk = o
                .vehicles
                .iter()
                .filter(|v| v.beyond_lane || v.lift_off)
                .count();
            let shown = at_risk.clamp(DELIVERED_VEHICLES.0, DELIVERED_VEHICLES.1);
            serde_json::json!({
                "bridge": o.bridge, "name": o.name, "state": o.state, "error": o.error,
                "level": o.level, "action": o.action, "reasons": o.reasons, "notes": o.notes,
                "record": o.record,
                "sections": o.sections.iter().map(|s| serde_json::json!({
                    "name": s.section.name, "level": s.level, "vehicles": s.vehicles,
                    "beyond_lane": s.beyond_lane, "lifted_off": s.lifted_off,
                    "worst_margin_m": s.worst_margin_m, "worst_vehicle": s.worst_vehicle})).collect::<Vec<_>>(),
                "vehicles": o.vehicles.iter().take(shown).collect::<Vec<_>>(),
                "vehicles_total": o.vehicles.len() + o.off_deck.len(),
                "ranking": format!("/v1/events/{}/bridges/{}", job.id, o.bridge),
            })
        })
        .collect();
    let payload = serde_json::json!({
        "type": kind,
        "timestamp": job.finished_at.clone().unwrap_or_else(crate::service::store::now_rfc3339),
        "data": {
            "event": job.id, "origin_time": request.origin_time, "station": request.station,
            "error": job.error, "bridges": bridges,
        },
    });
    (kind, payload.to_string())
}
