//! Every number of every request, at the extremes a hostile or careless client sends
//! (0, -0, the subnormals, ±1e308, NaN): the server answers 400 naming the field, or
//! accepts it and the run (or model, or response) it makes is sound: the job succeeds
//! and every number of its result is finite. Nothing accepted fails later.

mod common;

use std::collections::BTreeSet;
use std::time::{Duration, Instant};

use common::{client, Backend, Db, Server};
use reqwest::blocking::Client;
use serde_json::{json, Value};

/// What a client may send for a real number.
const EXTREMES: [f64; 6] = [0.0, -0.0, 5e-324, -5e-324, 1e308, -1e308];

/// One step into a JSON document.
#[derive(Debug, Clone)]
enum Step {
    Key(String),
    Index(usize),
}

/// Every number in `v`, as the path to it.
fn number_paths(v: &Value, at: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
    match v {
        Value::Number(_) => out.push(at.clone()),
        Value::Object(map) => {
            for (k, x) in map {
                at.push(Step::Key(k.clone()));
                number_paths(x, at, out);
                at.pop();
            }
        }
        Value::Array(items) => {
            for (i, x) in items.iter().enumerate() {
                at.push(Step::Index(i));
                number_paths(x, at, out);
                at.pop();
            }
        }
        _ => {}
    }
}

fn at_mut<'a>(v: &'a mut Value, path: &[Step]) -> &'a mut Value {
    path.iter().fold(v, |v, s| match s {
        Step::Key(k) => &mut v[k.as_str()],
        Step::Index(i) => &mut v[*i],
    })
}

/// The schema the document gives the value at `path` in a body of `schema`, through
/// `$ref`s, properties, items and the branches of `oneOf`.
fn schema_at(doc: &Value, schema: &Value, path: &[Step]) -> Option<Value> {
    if let Some(r) = schema["$ref"].as_str() {
        let name = r.trim_start_matches("#/components/schemas/");
        return schema_at(doc, &doc["components"]["schemas"][name], path);
    }
    let Some((step, rest)) = path.split_first() else {
        return Some(schema.clone());
    };
    // A free-form object (a synthetic record's spec): the document says nothing inside.
    let opaque = schema["type"] == "object"
        && schema.get("properties").is_none()
        && schema.get("oneOf").is_none();
    if opaque {
        return Some(json!({}));
    }
    let direct = match step {
        Step::Key(k) => schema["properties"].get(k.as_str()),
        Step::Index(_) => schema.get("items"),
    };
    if let Some(found) = direct.and_then(|next| schema_at(doc, next, rest)) {
        return Some(found);
    }
    ["oneOf", "anyOf"]
        .iter()
        .flat_map(|k| schema[*k].as_array().into_iter().flatten())
        .find_map(|branch| schema_at(doc, branch, path))
}

/// The values at and just beyond the ends of the range the schema states: the ends
/// (inclusive ones) are admissible, what lies beyond must be refused.
fn range_ends(schema: &Value, integer: bool) -> (Vec<Value>, Vec<Value>) {
    let (mut inside, mut outside) = (Vec::new(), Vec::new());
    let nudge = |v: f64, up: bool| {
        if integer {
            json!(if up { v as i64 + 1 } else { v as i64 - 1 })
        } else {
            let d = v.abs().max(1.0) * 1e-9;
            json!(if up { v + d } else { v - d })
        }
    };
    let exact = |v: f64| if integer { json!(v as i64) } else { json!(v) };
    if let Some(min) = schema["minimum"].as_f64() {
        inside.push(exact(min));
        outside.push(nudge(min, false));
    }
    if let Some(min) = schema["exclusiveMinimum"].as_f64() {
        outside.push(exact(min));
    }
    if let Some(max) = schema["maximum"].as_f64() {
        inside.push(exact(max));
        outside.push(nudge(max, true));
    }
    if let Some(max) = schema["exclusiveMaximum"].as_f64() {
        outside.push(exact(max));
    }
    // An integer below 0 cannot be sent as the unsigned number it is.
    outside.retain(|v| !(integer && v.as_i64().is_some_and(|v| v < 0)));
    (inside, outside)
}

/// Whether the range the schema states holds `v`.
fn admits(schema: &Value, v: f64) -> bool {
    let get = |k: &str| schema[k].as_f64();
    get("minimum").is_none_or(|m| v >= m)
        && get("maximum").is_none_or(|m| v <= m)
        && get("exclusiveMinimum").is_none_or(|m| v > m)
        && get("exclusiveMaximum").is_none_or(|m| v < m)
        && (get("minimum").is_some() || get("exclusiveMinimum").is_some())
}

/// The last object key on the path: the field a problem must name.
fn field_of(path: &[Step]) -> String {
    path.iter()
        .rev()
        .find_map(|s| match s {
            Step::Key(k) => Some(k.clone()),
            Step::Index(_) => None,
        })
        .unwrap_or_default()
}

fn show(path: &[Step]) -> String {
    path.iter()
        .map(|s| match s {
            Step::Key(k) => format!(".{k}"),
            Step::Index(i) => format!("[{i}]"),
        })
        .collect()
}

/// Whether every number in a result is finite: JSON has no NaN, so a non-finite number
/// is written as null; none of the measures checked here may be null.
fn nulls_in(v: &Value, at: &str, keys: &[&str], out: &mut Vec<String>) {
    match v {
        Value::Object(map) => {
            for (k, x) in map {
                if x.is_null() && keys.contains(&k.as_str()) {
                    out.push(format!("{at}.{k}"));
                }
                nulls_in(x, &format!("{at}.{k}"), keys, out);
            }
        }
        Value::Array(items) => {
            for (i, x) in items.iter().enumerate() {
                nulls_in(x, &format!("{at}[{i}]"), keys, out);
            }
        }
        _ => {}
    }
}

/// Waits for a job at `path` to end; its final document.
fn finished(c: &Client, s: &Server, path: &str) -> Value {
    let start = Instant::now();
    loop {
        let mut job: Value = c.get(s.url(path)).send().unwrap().json().unwrap();
        // An event's document holds its job under `event`.
        if job.get("state").is_none() {
            job = job["event"].clone();
        }
        let state = job["state"].as_str().unwrap_or_default();
        if ["succeeded", "failed", "cancelled", "done"].contains(&state) {
            return job;
        }
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "{path}: still {state}"
        );
        std::thread::sleep(Duration::from_millis(25));
    }
}

/// How a walk went: the surprises, each a line of the final report.
#[derive(Default)]
struct Walk {
    tried: usize,
    refused: usize,
    accepted: usize,
    wrong: Vec<String>,
    fields: BTreeSet<String>,
}

impl Walk {
    /// Sends every number of `base` at every extreme through `send`, which answers the
    /// status and body; `check` judges what an accepted value made (`Err`: why it is
    /// unsound). Only the paths (`.vehicles[0].speed_m_s`) that `only` accepts are walked.
    #[allow(clippy::too_many_arguments)]
    fn run(
        &mut self,
        what: &str,
        doc: &Value,
        schema: &Value,
        base: &Value,
        only: &dyn Fn(&str) -> bool,
        send: &mut dyn FnMut(&Value) -> (u16, Value),
        check: &mut dyn FnMut(&Value) -> Result<(), String>,
    ) {
        let (code, body) = send(base);
        assert!(
            (200..300).contains(&code),
            "{what}: the base is refused: {body}"
        );
        check(&body).unwrap_or_else(|e| panic!("{what}: the base is unsound: {e}"));
        let mut paths = Vec::new();
        number_paths(base, &mut Vec::new(), &mut paths);
        for path in paths.into_iter().filter(|p| only(&show(p))) {
            let field = field_of(&path);
            self.fields.insert(field.clone());
            let integer = at_mut(&mut base.clone(), &path).is_u64();
            let stated = schema_at(doc, schema, &path)
                .unwrap_or_else(|| panic!("{what}{}: not in the document", show(&path)));
            let (inside, outside) = range_ends(&stated, integer);
            let mut values: Vec<Value> = EXTREMES.iter().map(|&x| json!(x)).collect();
            if integer {
                values.extend([json!(0), json!(-1), json!(u64::MAX)]);
            }
            values.extend(inside);
            let beyond = outside.len();
            values.extend(outside);
            let first_beyond = values.len() - beyond;
            for (n, value) in values.into_iter().enumerate() {
                let mut body = base.clone();
                *at_mut(&mut body, &path) = value.clone();
                self.tried += 1;
                let (code, answer) = send(&body);
                let at = format!("{what}{} = {value}", show(&path));
                match code {
                    400 => {
                        self.refused += 1;
                        let detail = answer["detail"].as_str().unwrap_or_default();
                        // A value the document admits may still clash with another
                        // field (a window beyond the record); the problem names that one.
                        let admitted = value.as_f64().is_some_and(|v| admits(&stated, v));
                        let named = admitted
                            || detail.replace('.', "_").contains(&field)
                            || detail.contains(&field)
                            // serde's own message for a float where an integer goes
                            || (integer && detail.contains("invalid type"))
                            || (integer && detail.contains("invalid value"));
                        if !named {
                            self.wrong
                                .push(format!("{at}: 400 not naming `{field}`: {detail}"));
                        }
                    }
                    200..=299 if n >= first_beyond => self.wrong.push(format!(
                        "{at}: accepted, beyond the range the document states ({stated})"
                    )),
                    200..=299 => {
                        self.accepted += 1;
                        if std::env::var_os("BOUNDS_SHOW_ACCEPTED").is_some() {
                            eprintln!("accepted {at}");
                        }
                        if let Err(e) = check(&answer) {
                            self.wrong.push(format!("{at}: accepted, then {e}"));
                        }
                    }
                    _ => self.wrong.push(format!("{at}: {code} {answer}")),
                }
            }
        }
    }

    fn assert_sound(&self, what: &str, every: &[&str]) {
        let missing: Vec<&&str> = every
            .iter()
            .filter(|f| !self.fields.contains(**f))
            .collect();
        assert!(
            missing.is_empty(),
            "{what}: fields never walked: {missing:?}"
        );
        eprintln!(
            "{what}: {} values tried, {} refused, {} accepted and sound",
            self.tried,
            self.refused,
            self.accepted - self.wrong.len().min(self.accepted)
        );
        assert!(
            self.wrong.is_empty(),
            "{what}: {} of {} wrong:\n{}",
            self.wrong.len(),
            self.tried,
            self.wrong.join("\n")
        );
    }
}

fn send_json(c: &Client, s: &Server, method: &str, path: &str, body: &Value) -> (u16, Value) {
    let url = s.url(path);
    let request = match method {
        "PUT" => c.put(url),
        _ => c.post(url),
    };
    let r = request
        .header("content-type", "application/json")
        .body(serde_json::to_string(body).unwrap())
        .send()
        .unwrap();
    let code = r.status().as_u16();
    let text = r.text().unwrap();
    (
        code,
        serde_json::from_str(&text).unwrap_or(Value::String(text)),
    )
}

/// A job (`kind`: `simulations`, `studies`) followed to its end: sound when it
/// succeeded and its runs (at `/v1/{kind}/{id}/{results}`) have every measure a number.
fn job_is_sound(
    c: &Client,
    s: &Server,
    answer: &Value,
    kind: &str,
    results: &str,
) -> Result<(), String> {
    let id = answer["id"].as_str().ok_or("no job id")?;
    let job = finished(c, s, &format!("/v1/{kind}/{id}"));
    if job["state"] != "succeeded" {
        return Err(format!("the job {}: {}", job["state"], job["error"]));
    }
    let out: Value = c
        .get(s.url(&format!("/v1/{kind}/{id}/{results}")))
        .send()
        .unwrap()
        .json()
        .unwrap();
    if out["runs"].as_array().is_none_or(|r| r.is_empty()) {
        return Err(format!("no runs: {out}"));
    }
    let mut nulls = Vec::new();
    nulls_in(&out, results, MEASURES, &mut nulls);
    if nulls.is_empty() {
        Ok(())
    } else {
        Err(format!("non-finite measures: {nulls:?}"))
    }
}

fn simulation_is_sound(c: &Client, s: &Server, answer: &Value) -> Result<(), String> {
    job_is_sound(c, s, answer, "simulations", "result")
}

/// A 4 s run of `vehicle` at 20 m/s in `field` (window 1 to 4 s), followed to its end.
fn a_run_is_sound(c: &Client, s: &Server, field: Value, vehicle: &str) -> Result<(), String> {
    let (code, job) = send_json(
        c,
        s,
        "POST",
        "/v1/simulations",
        &json!({"field": field, "vehicles": [{"vehicle": vehicle, "speed_m_s": 20.0,
                "duration_s": 4.0, "window": {"kind": "explicit", "start_s": 1.0, "end_s": 4.0}}]}),
    );
    if code != 202 {
        return Err(format!("a run with it is refused: {code} {job}"));
    }
    simulation_is_sound(c, s, &job)
}

/// Measures every run has, whatever happened in it.
const MEASURES: &[&str] = &[
    "max_lateral_displacement_m",
    "max_abs_lateral_displacement_m",
    "max_load_transfer_ratio",
    "max_roll_rad",
    "max_yaw_rad",
];

/// The served document and the JSON body schema of `method path`.
fn body_schema(c: &Client, s: &Server, method: &str, path: &str) -> (Value, Value) {
    let doc: Value = c
        .get(s.url("/openapi.json"))
        .send()
        .unwrap()
        .json()
        .unwrap();
    let schema =
        doc["paths"][path][method]["requestBody"]["content"]["application/json"]["schema"].clone();
    assert!(
        schema.is_object(),
        "{method} {path}: no JSON body in the document"
    );
    (doc, schema)
}

fn car_params(c: &Client, s: &Server) -> Value {
    let car: Value = c
        .get(s.url("/v1/vehicles/car"))
        .send()
        .unwrap()
        .json()
        .unwrap();
    let mut params = car["params"].clone();
    params["name"] = json!("walked");
    params
}

#[test]
fn every_number_of_a_simulation_is_refused_by_name_or_runs_soundly() {
    let db = Db::new(Backend::Sqlite).unwrap();
    let s = Server::start(&db, &["--workers", "2"]);
    let c = client();
    let vehicle = car_params(&c, &s);
    let (doc, schema) = body_schema(&c, &s, "post", "/v1/simulations");
    let run = |window: Value| {
        json!({"vehicle": vehicle, "speed_m_s": 20.0, "origin_chainage_m": 100.0,
               "lane_offset_m": 0.5, "start_time_s": 1.0, "duration_s": 4.0, "window": window,
               "driver": {"reaction_time_s": 1.0, "deceleration_m_s2": 4.0}})
    };
    let mut walk = Walk::default();
    // The second window walks only itself: the rest is the first's.
    let every: &dyn Fn(&str) -> bool = &|_| true;
    let window_only: &dyn Fn(&str) -> bool = &|p| p.contains(".window");
    for (window, only) in [
        (
            json!({"kind": "explicit", "start_s": 1.0, "end_s": 4.0}),
            every,
        ),
        (
            json!({"kind": "after_ground_pga", "duration_s": 2.0}),
            window_only,
        ),
    ] {
        let base = json!({"field": "example", "vehicles": [run(window)],
            "solver": {"dt_s": 0.0025, "low_speed_m_s": 0.05, "rest_substeps": 4},
            "history": {"decimation": 10}, "lane_width_m": 3.5});
        walk.run(
            "simulation",
            &doc,
            &schema,
            &base,
            only,
            &mut |b| send_json(&c, &s, "POST", "/v1/simulations", b),
            &mut |a| simulation_is_sound(&c, &s, a),
        );
    }
    // A vehicle of one's own, as a patch on a preset: each accepted one runs.
    let (doc, schema) = body_schema(&c, &s, "post", "/v1/vehicles");
    let mut n = 0;
    walk.run(
        "vehicle",
        &doc,
        &schema,
        &json!({"name": "walked", "base": "car",
                "params": {"body_mass_kg": 1500.0, "cg_height_m": 0.5, "friction_coefficient": 0.9}}),
        &|_| true,
        &mut |b| {
            n += 1;
            let mut b = b.clone();
            b["name"] = json!(format!("walked-{n}"));
            send_json(&c, &s, "POST", "/v1/vehicles", &b)
        },
        &mut |a| {
            let name = a["name"].as_str().ok_or_else(|| format!("no name: {a}"))?;
            a_run_is_sound(&c, &s, json!("example"), name)
        },
    );
    walk.assert_sound(
        "simulation",
        &[
            "speed_m_s",
            "origin_chainage_m",
            "lane_offset_m",
            "start_time_s",
            "duration_s",
            "start_s",
            "end_s",
            "reaction_time_s",
            "deceleration_m_s2",
            "dt_s",
            "low_speed_m_s",
            "rest_substeps",
            "decimation",
            "lane_width_m",
            "body_mass_kg",
            "tyre_mass_kg",
            "roll_stiffness_n_m_per_rad",
            "friction_coefficient",
            "nominal_load_scale",
            "nominal_load_n",
            "unloaded_radius_m",
            "pcx1",
            "pky1",
            "qbz1",
        ],
    );
}

#[test]
fn every_number_of_a_study_is_refused_by_name_or_runs_soundly() {
    let db = Db::new(Backend::Sqlite).unwrap();
    let s = Server::start(&db, &["--workers", "2"]);
    let c = client();
    let (doc, schema) = body_schema(&c, &s, "post", "/v1/studies");
    let base = json!({
        "fields": ["example"],
        "solver": {"dt_s": 0.0025, "low_speed_m_s": 0.05, "rest_substeps": 4},
        "history": {"runs": [0], "decimation": 10},
        "sweeps": [
            {"vehicles": ["car"], "speeds_m_s": [20.0], "lane_offsets_m": [0.5],
             "origins": {"chainages_m": [100.0]}, "fields": [0], "pga": {"scales": [1.0]}},
            {"vehicles": ["bus"], "speeds_m_s": {"from": 10.0, "to": 20.0, "step": 10.0},
             "origins": {"nodes": [3]}, "pga": {"targets_m_s2": [2.0]}}
        ],
        "runs": [{"vehicle": "truck", "chainage_m": 200.0, "speed_m_s": 10.0,
                  "lane_offset_m": 0.0, "field": 0}],
        "duration_s": 4.0, "lane_width_m": 3.5,
        "window": {"kind": "explicit", "start_s": 1.0, "end_s": 4.0},
        "driver": {"reaction_time_s": 1.0, "deceleration_m_s2": 4.0}
    });
    let mut walk = Walk::default();
    walk.run(
        "study",
        &doc,
        &schema,
        &base,
        &|_| true,
        &mut |b| send_json(&c, &s, "POST", "/v1/studies", b),
        &mut |a| job_is_sound(&c, &s, a, "studies", "runs"),
    );
    walk.assert_sound(
        "study",
        &[
            "speeds_m_s",
            "lane_offsets_m",
            "chainages_m",
            "nodes",
            "fields",
            "scales",
            "targets_m_s2",
            "from",
            "to",
            "step",
            "chainage_m",
            "speed_m_s",
            "lane_offset_m",
            "field",
            "duration_s",
            "lane_width_m",
            "start_s",
            "end_s",
            "reaction_time_s",
            "deceleration_m_s2",
            "dt_s",
            "low_speed_m_s",
            "rest_substeps",
            "runs",
            "decimation",
        ],
    );
}

/// A response job, followed to its end: sound when it succeeded.
fn response_is_sound(c: &Client, s: &Server, answer: &Value) -> Result<(), String> {
    let id = answer["id"]
        .as_str()
        .ok_or_else(|| format!("no job id: {answer}"))?;
    let job = finished(c, s, &format!("/v1/response-jobs/{id}"));
    if job["state"] == "succeeded" {
        Ok(())
    } else {
        Err(format!(
            "the response job {}: {}",
            job["state"], job["error"]
        ))
    }
}

/// A stored bridge model is sound when the service can compute its deck response to a
/// real record: what every model is for.
fn model_is_sound(c: &Client, s: &Server, answer: &Value) -> Result<(), String> {
    let id = answer["bridge_model"]["id"]
        .as_str()
        .ok_or_else(|| format!("no model id: {answer}"))?;
    let mut nulls = Vec::new();
    nulls_in(
        answer,
        "model",
        &["frequencies_hz", "modes", "nodes"],
        &mut nulls,
    );
    if !nulls.is_empty() {
        return Err(format!("non-finite: {nulls:?}"));
    }
    let (code, job) = send_json(
        c,
        s,
        "POST",
        &format!("/v1/bridge-models/{id}/responses"),
        &json!({"ground_motion": "example-viaduct-record", "duration_s": 6.0}),
    );
    if code != 202 {
        return Err(format!("its response is refused: {code} {job}"));
    }
    response_is_sound(c, s, &job)
}

#[test]
fn every_number_of_a_bridge_model_is_refused_by_name_or_makes_a_sound_model() {
    let db = Db::new(Backend::Sqlite).unwrap();
    let s = Server::start(&db, &["--workers", "2"]);
    let c = client();
    let (doc, schema) = body_schema(&c, &s, "post", "/v1/bridge-models");
    let column = json!({"type": "column", "height_m": 12.0, "e_pa": 3.0e10, "g_pa": 1.25e10,
        "a_m2": 4.0, "i_x_m4": 1.3, "i_y_m4": 1.3, "j_m4": 2.2, "mass_kg_m": 10000.0});
    let viaduct = json!({"viaduct": {
        "spans_m": [30.0, 30.0],
        "section": {"e_pa": 3.3e10, "g_pa": 1.4e10, "a_m2": 6.0, "i_y_m4": 4.0, "i_z_m4": 40.0, "j_m4": 8.0},
        "mass_kg_m": 15000.0, "torsional_inertia_kg_m": 1.0e5, "node_spacing_m": 5.0,
        "damping_ratio": 0.02, "max_frequency_hz": 20.0, "max_modes": 8,
        "supports": [{"type": "springs", "k_n_m": [1.0e9, 1.0e9, 1.0e9], "k_rot_n_m_rad": [0.0, 1.0e8, 0.0]},
                     column, {"type": "roller"}]}});
    // Girders on bearings: a rigid base, a column with a pier cap, Rayleigh damping.
    let bearing = json!({"stiffness_n_m": {"x": 5.0e7, "y": 1.0e9, "z": 5.0e9},
                         "rotational_stiffness_n_m_rad": {"x": 5.0e9, "y": 1.0e6, "z": 1.0e6}});
    let on_bearings = json!({"viaduct": {
        "spans_m": [30.0, 30.0],
        "section": {"e_pa": 2.0e11, "g_pa": 7.7e10, "a_m2": 0.8, "i_y_m4": 1.0, "i_z_m4": 6.0, "j_m4": 0.5},
        "mass_kg_m": 12000.0, "node_spacing_m": 5.0, "max_frequency_hz": 20.0,
        "damping": {"rayleigh": {"a0": 0.2, "a1": 0.003}},
        "supports": [{"type": "fixed", "bearing": bearing},
                     {"type": "column", "height_m": 10.0, "e_pa": 3.0e10, "g_pa": 1.25e10,
                      "a_m2": 4.0, "i_x_m4": 1.3, "i_y_m4": 1.3, "j_m4": 2.2, "mass_kg_m": 10000.0,
                      "elements": 3, "bearing": bearing, "lumped_mass_kg": 1.0e5,
                      "rotary_inertia_kg_m2": [1.0e6, 3.0e5, 1.0e6]},
                     {"type": "fixed", "bearing": bearing}]}});
    let modal = json!({
        "nodes": [{"id": "1", "chainage_m": 0.0}, {"id": "2", "chainage_m": 25.0},
                  {"id": "3", "chainage_m": 50.0}],
        "modes": [{"period_s": 0.8, "damping_ratio": 0.02, "participation": [0.0, 1500.0, 0.0],
                   "shape": [[0.0, 0.0, 0.0], [0.0, 1.0e-3, 0.0], [0.0, 0.0, 0.0]],
                   "modal_mass_kg": 1.0}],
        "total_mass_kg": 1.0e6, "moving_mass_kg": [1.0e6, 1.0e6, 1.0e6]});
    let mut walk = Walk::default();
    let mut n = 0;
    for (what, base) in [
        ("viaduct", viaduct),
        ("viaduct on bearings", on_bearings),
        ("modal model", modal),
    ] {
        walk.run(
            what,
            &doc,
            &schema,
            &base,
            &|_| true,
            &mut |b| {
                n += 1;
                send_json(
                    &c,
                    &s,
                    "POST",
                    &format!("/v1/bridge-models?name=walk-{n}"),
                    b,
                )
            },
            &mut |a| model_is_sound(&c, &s, a),
        );
    }
    // The response of a model: its step, length and modes.
    let (code, model) = send_json(
        &c,
        &s,
        "POST",
        "/v1/bridge-models?name=responding",
        &json!({"nodes": [{"id": "1", "chainage_m": 0.0}, {"id": "2", "chainage_m": 25.0},
                          {"id": "3", "chainage_m": 50.0}],
                "modes": [{"period_s": 0.8, "damping_ratio": 0.02, "participation": [0.0, 1.0, 0.0],
                           "shape": [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]]}]}),
    );
    assert_eq!(code, 201, "{model}");
    let responses = format!(
        "/v1/bridge-models/{}/responses",
        model["bridge_model"]["id"].as_str().unwrap()
    );
    let (doc, schema) = body_schema(&c, &s, "post", "/v1/bridge-models/{id}/responses");
    walk.run(
        "response",
        &doc,
        &schema,
        &json!({"ground_motion": "example-viaduct-record", "dt_s": 0.01, "duration_s": 6.0, "modes": 1}),
        &|_| true,
        &mut |b| send_json(&c, &s, "POST", &responses, b),
        &mut |a| response_is_sound(&c, &s, a),
    );
    walk.assert_sound(
        "bridge model",
        &[
            "spans_m",
            "e_pa",
            "g_pa",
            "a_m2",
            "i_y_m4",
            "i_z_m4",
            "j_m4",
            "mass_kg_m",
            "torsional_inertia_kg_m",
            "node_spacing_m",
            "damping_ratio",
            "max_frequency_hz",
            "max_modes",
            "k_n_m",
            "k_rot_n_m_rad",
            "height_m",
            "i_x_m4",
            "chainage_m",
            "period_s",
            "participation",
            "shape",
            "modal_mass_kg",
            "total_mass_kg",
            "moving_mass_kg",
            "dt_s",
            "duration_s",
            "modes",
        ],
    );
}

/// A bridge of two 40 m spans in service, from the built-in viaduct: (bridge, model).
fn bridge_in_service(c: &Client, s: &Server) -> (String, String) {
    let (code, model) = send_json(
        c,
        s,
        "POST",
        "/v1/bridge-models?name=walked",
        &json!({"viaduct": {"spans_m": [40.0, 40.0],
            "section": {"e_pa": 3.3e10, "g_pa": 1.4e10, "a_m2": 7.5, "i_y_m4": 6.0, "i_z_m4": 60.0, "j_m4": 12.0},
            "mass_kg_m": 20000.0, "supports": [{"type": "roller"}, {"type": "pinned"}, {"type": "roller"}]}}),
    );
    assert_eq!(code, 201, "{model}");
    let bridge = model["bridge_model"]["bridge_id"]
        .as_str()
        .unwrap()
        .to_owned();
    let id = model["bridge_model"]["id"].as_str().unwrap().to_owned();
    (bridge, id)
}

/// An event's assessment, followed to its end: sound when it succeeded.
fn event_is_sound(c: &Client, s: &Server) -> Result<(), String> {
    let (code, event) = send_json(
        c,
        s,
        "POST",
        "/v1/events",
        &json!({"ground_motions": ["example-viaduct-record"], "origin_time": "2026-12-18T05:46:52Z"}),
    );
    if code != 202 {
        return Err(format!("the event is refused: {code} {event}"));
    }
    let id = event["id"].as_str().ok_or("no event id")?;
    let job = finished(c, s, &format!("/v1/events/{id}"));
    if job["state"] == "succeeded" {
        Ok(())
    } else {
        Err(format!("the event {}: {}", job["state"], job["error"]))
    }
}

#[test]
fn every_number_of_service_traffic_and_policy_is_refused_by_name_or_sound() {
    let db = Db::new(Backend::Sqlite).unwrap();
    let s = Server::start(&db, &["--workers", "2"]);
    let c = client();
    let (bridge, model) = bridge_in_service(&c, &s);
    let mut walk = Walk::default();
    let service = format!("/v1/bridges/{bridge}/service");
    let (doc, schema) = body_schema(&c, &s, "put", "/v1/bridges/{id}/service");
    walk.run(
        "service",
        &doc,
        &schema,
        &json!({"bridge_model": model, "lane_width_m": 3.5, "supports": [
            {"name": "A1", "chainage_m": 0.0}, {"name": "P1", "chainage_m": 40.0},
            {"name": "A2", "chainage_m": 80.0}]}),
        &|_| true,
        &mut |b| send_json(&c, &s, "PUT", &service, b),
        &mut |_| Ok(()),
    );
    // The service as the walk left it may be any of the accepted ones: reset it.
    let (code, answer) = send_json(&c, &s, "PUT", &service, &json!({"bridge_model": model}));
    assert_eq!(code, 200, "{answer}");
    let traffic = format!("/v1/bridges/{bridge}/traffic");
    let (doc, schema) = body_schema(&c, &s, "put", "/v1/bridges/{id}/traffic");
    walk.run(
        "traffic",
        &doc,
        &schema,
        &json!({"vehicles": [{"label": "t1", "vehicle": "truck", "chainage_m": 50.0,
                              "speed_m_s": 20.0, "lane_offset_m": 0.5}]}),
        &|_| true,
        &mut |b| send_json(&c, &s, "PUT", &traffic, b),
        // Traffic is what an event assesses: each accepted snapshot is assessed.
        &mut |_| event_is_sound(&c, &s),
    );
    let policy: Value = c.get(s.url("/v1/policy")).send().unwrap().json().unwrap();
    let (doc, schema) = body_schema(&c, &s, "put", "/v1/policy");
    let spec = policy.get("policy").cloned().unwrap_or(policy);
    let spec = json!({"levels": spec["levels"], "rules": spec["rules"], "actions": spec["actions"],
                      "traffic_max_age_s": spec["traffic_max_age_s"]});
    walk.run(
        "policy",
        &doc,
        &schema,
        &spec,
        &|_| true,
        &mut |b| send_json(&c, &s, "PUT", "/v1/policy", b),
        &mut |_| Ok(()),
    );
    walk.assert_sound(
        "service, traffic and policy",
        &[
            "lane_width_m",
            "chainage_m",
            "speed_m_s",
            "lane_offset_m",
            "at_least",
            "traffic_max_age_s",
        ],
    );
}

#[test]
fn every_number_of_a_synthetic_record_and_of_the_queries_is_refused_by_name_or_sound() {
    let db = Db::new(Backend::Sqlite).unwrap();
    let s = Server::start(&db, &["--workers", "2"]);
    let c = client();
    let (doc, schema) = body_schema(&c, &s, "post", "/v1/ground-motions/synthetic");
    let mut walk = Walk::default();
    let spec = json!({"spec": {
        "filter": {"kind": "clough_penzien", "f_g_hz": 2.5, "zeta_g": 0.6, "f_f_hz": 0.2, "zeta_f": 0.6},
        "envelope": {"kind": "saragoni_hart", "epsilon": 0.2, "eta": 0.05},
        "pga_m_s2": [2.0, 2.0, 1.0], "seed": 1, "dt_s": 0.01, "duration_s": 12.0,
        "match_spectrum": {"periods_s": [0.1, 1.0], "sa_m_s2": [5.0, 2.0]}}});
    walk.run(
        "synthetic record",
        &doc,
        &schema,
        &spec,
        &|_| true,
        &mut |b| send_json(&c, &s, "POST", "/v1/ground-motions/synthetic", b),
        // A record is for shaking vehicles: one runs on it.
        &mut |a| {
            let id = a["ground_motion"]["id"]
                .as_str()
                .or(a["id"].as_str())
                .ok_or_else(|| format!("no record id: {a}"))?;
            a_run_is_sound(&c, &s, json!({"ground_motion": id}), "car")
        },
    );
    walk.assert_sound(
        "synthetic record",
        &[
            "f_g_hz",
            "zeta_g",
            "f_f_hz",
            "zeta_f",
            "epsilon",
            "eta",
            "pga_m_s2",
            "seed",
            "dt_s",
            "duration_s",
            "periods_s",
            "sa_m_s2",
        ],
    );

    // The queries: a record's interval, a page's size, a history's decimation.
    let (code, job) = send_json(
        &c,
        &s,
        "POST",
        "/v1/simulations",
        &json!({"field": "example", "history": {"decimation": 1},
                "vehicles": [{"vehicle": "car", "speed_m_s": 20.0, "duration_s": 6.0}]}),
    );
    assert_eq!(code, 202, "{job}");
    let id = job["id"].as_str().unwrap().to_owned();
    assert_eq!(
        finished(&c, &s, &format!("/v1/simulations/{id}"))["state"],
        "succeeded"
    );
    let record: String = (0..400)
        .map(|k| format!("{}\n", (k as f64 * 0.3).sin() * 0.1))
        .collect();
    let texts = [
        "0", "-0", "5e-324", "-5e-324", "1e308", "-1e308", "NaN", "inf", "-1", "1e400",
    ];
    let mut wrong = Vec::new();
    for text in texts {
        let queries = [
            (
                "dt_s",
                "POST",
                format!("/v1/ground-motions?units=g&axes=x&dt_s={text}"),
            ),
            ("limit", "GET", format!("/v1/simulations?limit={text}")),
            (
                "limit",
                "GET",
                format!("/v1/studies/{id}/runs?limit={text}"),
            ),
            (
                "decimation",
                "GET",
                format!("/v1/simulations/{id}/runs/0/history?decimation={text}"),
            ),
        ];
        for (name, method, path) in queries {
            let r = match method {
                "POST" => c.post(s.url(&path)).body(record.clone()),
                _ => c.get(s.url(&path)),
            }
            .send()
            .unwrap();
            let code = r.status().as_u16();
            let kind = r
                .headers()
                .get("content-type")
                .map(|v| v.to_str().unwrap().to_owned());
            let body = r.text().unwrap();
            let problem = kind.as_deref() == Some("application/problem+json");
            match code {
                // The studies path with a simulation's id: 404, as it should be, after
                // the query has been read.
                400 | 404 if problem && (code == 404 || body.contains(name)) => {}
                200..=299 if ["0", "-0", "5e-324", "-5e-324", "-1"].contains(&text) => {
                    wrong.push(format!("{method} {path}: {code}, accepted"))
                }
                200..=299 => {}
                _ => wrong.push(format!("{method} {path}: {code} {kind:?} {body}")),
            }
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}
