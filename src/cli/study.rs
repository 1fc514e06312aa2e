//! `quakedrive study STUDY.json`: a study from a JSON file, run on every core with a
//! progress bar on the terminal, answered as JSON (the runs, the curves against speed,
//! origin and PGA, the fragility fits and the ranking).
//!
//! The file is what `POST /v1/studies` takes, except that its `fields` are `"example"` or
//! files: `{"ground": ["elcentro.txt"], "ground_units": "g", "axes": "X=#1,Y=#1,Z=0.667*#1",
//! "bridge": ["nodes.csv", "deck_accel_X.out", "deck_accel_Y.out", "deck_accel_Z.out"]}`,
//! paths relative to the study file.

use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Mutex;

use serde::Deserialize;
use serde_json::json;

use super::load::{load_field, read_file, BridgeArgs, GroundArgs};
use crate::example::example_field;
use crate::input::assemble::RecordMismatch;
use crate::input::bridge::files::{DeckFileOptions, DeckFormat};
use crate::input::{AccelUnits, MotionFormat};
use crate::sim::{ExcitationField, RiskSummary, SolverOptions};
use crate::study::{self, Axis, RunMeasures, StudySpec};

/// A study file.
#[derive(Debug)]
struct StudyFile {
    /// The fields (default: the bundled example).
    fields: Vec<FieldFile>,
    /// Solver settings.
    solver: Option<SolverOptions>,
    spec: StudySpec,
}

impl StudyFile {
    /// `fields` and `solver` out, the rest exactly a study (unknown keys are errors).
    fn parse(bytes: &[u8]) -> Result<StudyFile, String> {
        let mut map: serde_json::Map<String, serde_json::Value> =
            serde_json::from_slice(bytes).map_err(|e| e.to_string())?;
        let fields = match map.remove("fields") {
            None => Vec::new(),
            Some(v) => serde_json::from_value(v).map_err(|e| format!("fields: {e}"))?,
        };
        let solver = map
            .remove("solver")
            .map(serde_json::from_value::<Option<SolverOptions>>)
            .transpose()
            .map_err(|e| format!("solver: {e}"))?
            .flatten();
        let spec =
            serde_json::from_value(serde_json::Value::Object(map)).map_err(|e| e.to_string())?;
        Ok(StudyFile {
            fields,
            solver,
            spec,
        })
    }
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum FieldFile {
    /// `"example"` or `"viaduct"`.
    Named(String),
    /// Record and deck-response files.
    Files(FieldFiles),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FieldFiles {
    ground: Vec<PathBuf>,
    #[serde(default)]
    ground_units: Option<String>,
    #[serde(default)]
    ground_format: Option<String>,
    #[serde(default)]
    ground_dt_s: Option<f64>,
    #[serde(default)]
    axes: Option<String>,
    #[serde(default)]
    bridge: Vec<PathBuf>,
    #[serde(default)]
    bridge_format: Option<DeckFormat>,
    #[serde(default)]
    bridge_units: Option<String>,
    #[serde(default)]
    recorders: Vec<String>,
    #[serde(default)]
    relative: bool,
    #[serde(default)]
    mismatch: RecordMismatch,
}

fn units(text: &Option<String>, what: &str) -> Result<Option<AccelUnits>, String> {
    text.as_deref()
        .map(|u| AccelUnits::parse(u).ok_or_else(|| format!("{what}: `{u}` is not g, gal or m/s2")))
        .transpose()
}

fn load(field: &FieldFile, base: &Path, at: &str) -> Result<ExcitationField, String> {
    let files = match field {
        FieldFile::Named(name) if name == "example" => return Ok(example_field()),
        FieldFile::Named(name) if name == "viaduct" => {
            return crate::example::viaduct::viaduct_field()
        }
        FieldFile::Named(name) => {
            return Err(format!(
                "{at}: `{name}` is not \"example\", \"viaduct\" or files"
            ))
        }
        FieldFile::Files(f) => f,
    };
    let at_file = |p: &PathBuf| {
        if p.is_absolute() {
            p.clone()
        } else {
            base.join(p)
        }
    };
    let ground = GroundArgs {
        files: files.ground.iter().map(at_file).collect(),
        format: files
            .ground_format
            .as_deref()
            .map(MotionFormat::parse)
            .transpose()
            .map_err(|e| format!("{at}.ground_format: {e}"))?,
        units: units(&files.ground_units, &format!("{at}.ground_units"))?,
        dt_s: files.ground_dt_s,
        axes: files
            .axes
            .as_deref()
            .map(str::parse)
            .transpose()
            .map_err(|e| format!("{at}.axes: {e}"))?,
    };
    let bridge = (!files.bridge.is_empty()).then(|| BridgeArgs {
        files: files.bridge.iter().map(at_file).collect(),
        options: DeckFileOptions {
            format: files.bridge_format,
            recorders: files.recorders.clone(),
            relative: files.relative,
            units: None,
        },
        mismatch: files.mismatch,
    });
    let mut bridge = bridge;
    if let Some(b) = bridge.as_mut() {
        b.options.units = units(&files.bridge_units, &format!("{at}.bridge_units"))?;
    }
    load_field(&ground, bridge.as_ref())
        .map(|l| l.field)
        .map_err(|e| format!("{at}: {e}"))
}

/// A record's name for titles: what its header says it is, else its file's name.
fn record_name(file: Option<&PathBuf>, base: &Path) -> String {
    let Some(file) = file else {
        return "record".to_owned();
    };
    let path = if file.is_absolute() {
        file.clone()
    } else {
        base.join(file)
    };
    let shown = file
        .file_name()
        .map_or_else(|| "record".to_owned(), |n| n.to_string_lossy().into_owned());
    std::fs::read(&path)
        .ok()
        .and_then(|bytes| {
            crate::input::motion::read_record(&bytes, &shown, &crate::input::ReadOptions::default())
                .ok()
        })
        .and_then(|r| r.metadata.display_name())
        .unwrap_or(shown)
}

/// Runs the study in `path` and returns its answer as JSON text; with `plot_dir`, writes
/// its plots there too in `format` (`speed`, `origin`, `pga`, `risk-map`, `fragility`:
/// those the study has curves for).
pub fn run_study_file(
    path: &Path,
    progress: bool,
    plot_dir: Option<&Path>,
    format: crate::plot::Format,
) -> Result<String, String> {
    let bytes = read_file(path)?;
    let file = StudyFile::parse(&bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    let base = path.parent().unwrap_or(Path::new("."));
    let field_names: Vec<String> = if file.fields.is_empty() {
        vec!["bundled example".to_owned()]
    } else {
        file.fields
            .iter()
            .map(|f| match f {
                FieldFile::Named(n) => format!("bundled {n}"),
                FieldFile::Files(f) => record_name(f.ground.first(), base),
            })
            .collect()
    };
    let fields: Vec<ExcitationField> = if file.fields.is_empty() {
        vec![example_field()]
    } else {
        file.fields
            .iter()
            .enumerate()
            .map(|(i, f)| load(f, base, &format!("fields[{i}]")))
            .collect::<Result<_, _>>()?
    };
    let refs: Vec<&ExcitationField> = fields.iter().collect();
    let options = file.solver.unwrap_or_default();
    options.validate().map_err(|e| format!("solver: {e}"))?;
    let runs = file.spec.expand(&refs)?;
    let bar = if progress {
        indicatif::ProgressBar::new(runs.len() as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} (eta {eta})")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let results: Mutex<Vec<Option<Result<RiskSummary, String>>>> =
        Mutex::new(vec![None; runs.len()]);
    let indices: Vec<usize> = (0..runs.len()).collect();
    study::run_all(
        &refs,
        &runs,
        &indices,
        &options,
        crate::sim::SimdLevel::best(),
        &AtomicBool::new(false),
        &|i, r| {
            if let Ok(mut all) = results.lock() {
                all[i] = Some(r.map_err(|e| e.to_string()));
            }
            bar.inc(1);
        },
    );
    bar.finish_and_clear();
    let results = results.into_inner().map_err(|e| e.to_string())?;
    let lane = file.spec.lane_width_m();
    let mut done = Vec::with_capacity(runs.len());
    let mut rows = Vec::with_capacity(runs.len());
    for (i, (run, result)) in runs.iter().zip(results).enumerate() {
        let summary = result
            .ok_or_else(|| format!("run {i} did not finish"))?
            .map_err(|e| format!("run {i}: {e}"))?;
        let m = RunMeasures::new(i, &summary, run.scenario.vehicle.width_m, lane);
        let s = &run.scenario;
        rows.push(json!({"run": i, "field": run.field, "vehicle": s.vehicle.name, "speed_m_s": s.speed_m_s,
                         "origin_chainage_m": run.origin_chainage_m, "lane_offset_m": s.lane_offset_m,
                         "travel": s.travel, "pga_m_s2": run.pga_m_s2, "measures": m, "summary": summary}));
        done.push((i, m));
    }
    let (speed, origin, pga) = (
        study::curves(&runs, &done, Axis::SpeedMS),
        study::curves(&runs, &done, Axis::OriginChainageM),
        study::curves(&runs, &done, Axis::PgaMS2),
    );
    if let Some(dir) = plot_dir {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        let place = if field_names.len() == 1 {
            field_names[0].clone()
        } else {
            format!("{} earthquakes", field_names.len())
        };
        // The embedded viaduct's piers and abutments, where every field is on it.
        let on_viaduct = !file.fields.is_empty()
            && file
                .fields
                .iter()
                .all(|f| matches!(f, FieldFile::Named(n) if n == "viaduct"));
        let supports = if on_viaduct {
            crate::service::store::embedded::viaduct_supports()
        } else {
            Vec::new()
        };
        let mut plots = Vec::new();
        for (name, curves) in [("speed", &speed), ("origin", &origin), ("pga", &pga)] {
            if !curves.is_empty() {
                plots.push((
                    name,
                    crate::plot::displacement_curves(curves, &field_names, &place),
                ));
            }
        }
        if !origin.is_empty() {
            plots.push((
                "risk-map",
                crate::plot::risk_map(&origin, &field_names, &place, &supports),
            ));
        }
        let fragility = study::fragility_curves(&runs, &done);
        if !fragility.is_empty() {
            plots.push((
                "fragility",
                crate::plot::fragility(&fragility, &field_names, &place),
            ));
        }
        for (name, figure) in plots {
            let at = dir.join(format!("{name}.{}", format.extension()));
            let bytes = figure.render(format).map_err(|e| e.to_string())?;
            std::fs::write(&at, bytes).map_err(|e| format!("{}: {e}", at.display()))?;
        }
    }
    // The service's shape: a run on a field without a bridge always counts.
    let road: Vec<bool> = fields.iter().map(|f| f.deck().is_none()).collect();
    let answer = json!({
        "runs": rows,
        "curves": {"speed": speed, "origin": origin, "pga": pga},
        "fragility": study::fragility_curves(&runs, &done),
        "ranking": study::rank(&runs, &done, &road),
    });
    serde_json::to_string_pretty(&answer).map_err(|e| e.to_string())
}
