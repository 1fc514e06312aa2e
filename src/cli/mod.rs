//! The `quakedrive` command line: argument parsing and the commands. The binary's
//! `main` only calls [`main`]; each command reads its inputs, calls the library, and
//! prints JSON on stdout (notes and errors on stderr).

pub mod load;
pub mod study;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};

use crate::example::example_field;
use crate::input::assemble::RecordMismatch;
use crate::input::axes::{AxisMap, Selector};
use crate::input::bridge::files::{DeckFileOptions, DeckFormat};
use crate::input::{AccelUnits, MotionFormat, ReadOptions};
use crate::service::store::Database;
use crate::sim::{
    simulate, Channel, ExcitationField, HistoryRequest, Origin, Preset, Scenario, SolverOptions,
    SummaryWindow, Travel, VehicleParams,
};
use load::{load_field, BridgeArgs, GroundArgs};

#[derive(Parser)]
#[command(
    name = "quakedrive",
    version,
    about = "Seismic risk of vehicles running on bridges"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

// Parsed once per process: the size of the variants does not matter.
#[allow(clippy::large_enum_variant)]
/// The service's settings.
#[derive(Debug, clap::Args)]
struct ServeArgs {
    /// Address to listen on (port 0: any free port; the first line on stdout says which).
    #[arg(long, env = "QUAKEDRIVE_LISTEN", default_value = "127.0.0.1:8080")]
    listen: std::net::SocketAddr,
    /// Directory of the embedded database (created when missing).
    #[arg(long, env = "QUAKEDRIVE_DATA_DIR", default_value = "quakedrive-data")]
    data_dir: PathBuf,
    /// Database URL, e.g. postgres://user@host:5432/quakedrive (default: the
    /// embedded SQLite database in --data-dir).
    #[arg(long, env = "DATABASE_URL")]
    database_url: Option<String>,
    /// Jobs run at the same time (default: the number of cores).
    #[arg(long, env = "QUAKEDRIVE_WORKERS")]
    workers: Option<usize>,
    /// Queued jobs accepted before submissions are answered 503.
    #[arg(long, env = "QUAKEDRIVE_QUEUE_DEPTH", default_value_t = 10_000)]
    queue_depth: u64,
    /// Largest upload (request body) [MiB].
    #[arg(long, env = "QUAKEDRIVE_UPLOAD_LIMIT_MIB", default_value_t = 256)]
    upload_limit_mib: usize,
    /// Development mode: accept requests without an API key (as tenant
    /// `anonymous`); refused unless --listen is a loopback address.
    #[arg(long, env = "QUAKEDRIVE_ALLOW_ANONYMOUS")]
    allow_anonymous: bool,
    /// Origin a browser dashboard may call from (CORS), e.g. https://dash.example;
    /// repeat for several.
    #[arg(
        long = "cors-origin",
        env = "QUAKEDRIVE_CORS_ORIGINS",
        value_delimiter = ','
    )]
    cors_origins: Vec<String>,
    /// Longest time to produce a response [s] (408 beyond).
    #[arg(long, env = "QUAKEDRIVE_REQUEST_TIMEOUT_S", default_value_t = 60)]
    request_timeout_s: u64,
    /// Requests handled at once; beyond, 503 with Retry-After.
    #[arg(long, env = "QUAKEDRIVE_MAX_REQUESTS", default_value_t = 512)]
    max_requests: usize,
    /// Seconds a client has to send a request's headers (from connecting, or from the
    /// previous response on a kept-alive connection); then the connection is closed.
    #[arg(long, env = "QUAKEDRIVE_HEADER_TIMEOUT_S", default_value_t = 30)]
    header_timeout_s: u64,
    /// Connections open at once; beyond, new ones wait to be accepted (default: the
    /// open-file limit less 64, at most 4096).
    #[arg(long, env = "QUAKEDRIVE_MAX_CONNECTIONS")]
    max_connections: Option<usize>,
    /// Connections one client address may hold open at once; beyond, 503 with
    /// Retry-After at once (default: half of --max-connections), so that one host cannot
    /// take every connection from the others.
    #[arg(long, env = "QUAKEDRIVE_MAX_CONNECTIONS_PER_IP")]
    max_connections_per_ip: Option<usize>,
    /// Uploads parsed at once; beyond, 503 with Retry-After.
    #[arg(long, env = "QUAKEDRIVE_MAX_UPLOADS", default_value_t = 4)]
    max_uploads: usize,
    /// Slowest average rate [KiB/s] an upload's body may arrive at after its first 5 s
    /// (408 beyond, so that stalled senders do not hold the upload slots); 0: any.
    #[arg(long, env = "QUAKEDRIVE_MIN_UPLOAD_RATE_KIB_S", default_value_t = 16)]
    min_upload_rate_kib_s: u64,
    /// On SIGTERM or Ctrl-C, seconds running jobs may take to finish before they are
    /// interrupted and queued again for the next start.
    #[arg(long, env = "QUAKEDRIVE_SHUTDOWN_GRACE_S", default_value_t = 30)]
    shutdown_grace_s: u64,
    /// Log as JSON lines (for log collectors) instead of text.
    #[arg(long, env = "QUAKEDRIVE_LOG_JSON")]
    log_json: bool,
    #[command(flatten)]
    scale_out: ScaleOutArgs,
    #[command(flatten)]
    webhooks: WebhookArgs,
}

/// How webhooks are delivered (docs/operations.md).
#[derive(Debug, clap::Args)]
struct WebhookArgs {
    /// A private or loopback network deliveries may reach, e.g. `10.20.0.0/16` (repeat
    /// for more). Without, only public addresses are: a subscription must not make the
    /// server reach what only it can (SSRF).
    #[arg(
        long = "webhook-allow-cidr",
        env = "QUAKEDRIVE_WEBHOOK_ALLOW_CIDRS",
        value_delimiter = ','
    )]
    webhook_allow_cidrs: Vec<String>,
    /// Waits between the attempts of a failed delivery (after the last, it fails).
    #[arg(
        long,
        env = "QUAKEDRIVE_WEBHOOK_RETRY_SCHEDULE",
        default_value = "5s,5m,30m,2h,5h,10h,10h"
    )]
    webhook_retry_schedule: String,
    /// Seconds a receiver has to answer a delivery.
    #[arg(long, env = "QUAKEDRIVE_WEBHOOK_TIMEOUT_S", default_value_t = 30.0)]
    webhook_timeout_s: f64,
}

impl WebhookArgs {
    fn settings(&self) -> Result<crate::service::webhooks::WebhookSettings, String> {
        use crate::service::webhooks::WebhookSettings;
        let allow = self
            .webhook_allow_cidrs
            .iter()
            .filter(|c| !c.trim().is_empty())
            .map(|c| {
                c.trim().parse::<ipnet::IpNet>().map_err(|e| {
                    format!("--webhook-allow-cidr `{c}`: {e} (give a network such as 10.0.0.0/8 or 127.0.0.1/32)")
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        if !(self.webhook_timeout_s.is_finite()
            && self.webhook_timeout_s > 0.0
            && self.webhook_timeout_s <= 300.0)
        {
            return Err(format!(
                "--webhook-timeout-s {}: give 0 to 300 s",
                self.webhook_timeout_s
            ));
        }
        Ok(WebhookSettings {
            retry_schedule: WebhookSettings::parse_schedule(&self.webhook_retry_schedule)?,
            timeout: std::time::Duration::from_secs_f64(self.webhook_timeout_s),
            addresses: crate::service::webhooks::ssrf::AddressPolicy { allow },
            ..WebhookSettings::default()
        })
    }
}

/// How processes share the work (docs/deploy.md).
#[derive(Debug, clap::Args)]
struct ScaleOutArgs {
    /// What this process does: `api` (accept and read), `worker` (claim and run; serves
    /// only /healthz, /readyz and /metrics) or `all`. Separate roles need PostgreSQL.
    #[arg(long, env = "QUAKEDRIVE_ROLE", value_enum, default_value = "all")]
    role: crate::service::Role,
    /// Seconds a worker holds a shard without renewing its lease; a killed worker's
    /// shards run elsewhere this long after its last heartbeat (every third of it).
    #[arg(long, env = "QUAKEDRIVE_LEASE_S", default_value_t = 30.0)]
    lease_s: f64,
    /// Attempts of a shard that store no new run after which it fails its job, with the
    /// last error: a lost worker (expired lease, or on the embedded database a crash
    /// of the process), or a store failure. Attempts that stored runs do not count.
    #[arg(long, env = "QUAKEDRIVE_MAX_ATTEMPTS", default_value_t = 3)]
    max_attempts: u32,
    /// Runs per shard of a study (0: from the study's size, at least 256, at most about
    /// 1000 shards). Set by the API processes.
    #[arg(long, env = "QUAKEDRIVE_SHARD_RUNS", default_value_t = 0)]
    shard_runs: usize,
    /// Seconds between an idle worker's looks for work, and an open event stream's reads
    /// of its feed, when no notification came.
    #[arg(long, env = "QUAKEDRIVE_POLL_S", default_value_t = 2.0)]
    poll_s: f64,
    /// Connections to PostgreSQL this process may hold (default 16), plus one that
    /// listens for notifications; size PostgreSQL's max_connections for all processes.
    #[arg(long, env = "QUAKEDRIVE_DB_MAX_CONNECTIONS")]
    db_max_connections: Option<u32>,
    /// Instruction set of the batch solver: `auto` (the widest this CPU has), `avx512`,
    /// `avx2`, `neon`, or `off` (the scalar solver for every run).
    #[arg(long, env = "QUAKEDRIVE_SIMD", default_value = "auto")]
    simd: String,
}

// Parsed once per process: the size of its variants does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand)]
enum Command {
    /// Run a vehicle on the bundled example bridge and synthetic earthquake and print the
    /// risk summary as JSON.
    Demo {
        #[command(flatten)]
        run: RunArgs,
    },
    /// Run a vehicle on a bridge (or road) from record and deck-response files and print
    /// the risk summary as JSON.
    Simulate {
        #[command(flatten)]
        ground: GroundFlags,
        /// Deck node table (CSV: node id, chainage) followed by the deck response files
        /// (OpenSees recorder output, one direction per file named *_X, *_Y, *_Z, or a wide
        /// CSV); or a JSON deck response alone (it holds its nodes: what `deck-response
        /// --out` writes). Omit for a vehicle on the road.
        #[arg(long, num_args = 1.., value_name = "NODES RESPONSE")]
        bridge: Vec<PathBuf>,
        /// Format of the deck response files (default: from the extension; .out and .txt
        /// are OpenSees).
        #[arg(long, value_enum)]
        bridge_format: Option<DeckFormat>,
        /// OpenSees recorder command of each response file, in order (gives the node
        /// order, the direction and whether -timeSeries made them absolute).
        #[arg(long = "recorder", value_name = "COMMAND")]
        recorders: Vec<String>,
        /// The deck accelerations are relative to the ground (the ground motion is added).
        #[arg(long)]
        relative: bool,
        /// Units of the deck accelerations (default m/s^2).
        #[arg(long, value_parser = parse_units)]
        bridge_units: Option<AccelUnits>,
        /// A deck response that ends before the record (computed under another record,
        /// or cut short) is refused; `accept` uses it as it is (runs end where it ends).
        #[arg(long, value_enum, default_value_t = RecordMismatch::Refuse)]
        mismatch: RecordMismatch,
        #[command(flatten)]
        run: RunArgs,
    },
    /// Print the intensity measures of a record as JSON: PGA (m/s^2), PGV, PGD, Arias
    /// intensity, significant and bracketed durations, response spectra, the JMA
    /// instrumental intensity (three components) and the spectrum intensity SI.
    Motion {
        /// Record files; the components of all files are numbered #1, #2, ... in order.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Format of the files (default: detected from the content).
        #[arg(long, value_parser = parse_format)]
        format: Option<MotionFormat>,
        /// Units of the values when the files do not state them: g, gal, m/s2.
        #[arg(long, value_parser = parse_units)]
        units: Option<AccelUnits>,
        /// Sample interval [s] of one-column text records.
        #[arg(long)]
        dt: Option<f64>,
        /// Up to three components to measure together, by name or #number (default:
        /// all, when there are at most three).
        #[arg(long, value_delimiter = ',', value_parser = parse_selector)]
        components: Vec<Selector>,
        /// Periods [s] of the response spectra, comma-separated (default: 50 periods
        /// log-spaced from 0.02 to 10 s).
        #[arg(long, value_delimiter = ',')]
        periods: Vec<f64>,
        /// Damping ratio of the response spectra.
        #[arg(long, default_value_t = 0.05)]
        damping: f64,
    },
    /// Print the preset vehicles (car, bus, truck) as JSON.
    Presets,
    /// Write the bundled example as the files other programs make (a three-component
    /// PEER AT2 record, a node table, OpenSees recorder output of the deck, a viaduct
    /// spec, a study file, a vehicle file) into DIR, for the README's commands; prints
    /// the paths written.
    ExampleFiles {
        /// The directory (made if missing; files of these names in it are replaced).
        dir: PathBuf,
    },
    /// Run a study from a JSON file (sweeps of speed, origin and PGA, the paper's
    /// `"paper": "fig6"`, traffic snapshots; docs/studies.md) on every core and print its
    /// runs, curves, fragility fits and ranking as JSON.
    Study {
        /// The study file.
        file: PathBuf,
        /// Write the answer here instead of stdout.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Write the plots (speed, origin, pga, risk-map, fragility: those the study has
        /// curves for) into this directory, as SVG.
        #[arg(long, visible_alias = "plot-dir")]
        svg_dir: Option<PathBuf>,
        /// Write the plots as PNG instead (rendered in-process, the font embedded).
        #[arg(long, requires = "svg_dir")]
        png: bool,
    },
    /// Run the HTTP service on an embedded SQLite database in --data-dir, or on the
    /// PostgreSQL database of --database-url.
    Serve(ServeArgs),
    /// Make a synthetic three-component ground motion (Kanai–Tajimi or Clough–Penzien
    /// filtered noise, an envelope, target PGA, optional spectrum matching) from a JSON
    /// spec (docs/inputs.md) and write it as a JSON record (`x`, `y`, `z` on the deck axes)
    /// that `motion`, `simulate`, `deck-response` and the service read.
    Synth {
        /// The spec: {"filter": {"kind": "kanai_tajimi", "f_g_hz": 2.5, "zeta_g": 0.6},
        /// "pga_m_s2": [3, 3, 2], "seed": 1, ...}.
        spec: PathBuf,
        /// Where to write the record; `-` for stdout.
        #[arg(long, default_value = "-")]
        out: PathBuf,
    },
    /// Build a continuous girder viaduct with the built-in finite-element model (3D
    /// beams, supports, eigen-solution) and write its modal model (JSON), which
    /// `deck-response --modes` and `POST /v1/bridge-models` read.
    Viaduct {
        /// The spec (docs/inputs.md): {"spans_m": [...], "section": {"e_pa", "g_pa",
        /// "a_m2", "i_y_m4", "i_z_m4", "j_m4"}, "mass_kg_m", "supports": [{"type":
        /// "pinned"}, ...]}; or `example` for the embedded default viaduct.
        spec: PathBuf,
        /// Where to write the modal model; `-` for stdout.
        #[arg(long, default_value = "-")]
        out: PathBuf,
        /// Also write the deck node table (CSV: node, chainage_m) here, for `simulate
        /// --bridge NODES RESPONSE`.
        #[arg(long, value_name = "FILE")]
        nodes_out: Option<PathBuf>,
        /// Also write the spec, defaults filled in, here (with `example`: the embedded
        /// default's spec, to edit or to post as `{"viaduct": SPEC}`).
        #[arg(long, value_name = "FILE")]
        spec_out: Option<PathBuf>,
    },
    /// Compute a bridge deck's absolute accelerations under a ground motion from the
    /// bridge's modes (modal superposition) and write them as a deck-response JSON file,
    /// which `simulate --bridge` and the service's uploads read like FE output.
    DeckResponse {
        #[command(flatten)]
        ground: GroundFlags,
        /// The modal model: a JSON file (docs/inputs.md), or the modes table (CSV:
        /// mode, period_s, damping_ratio, gamma_x/y/z, ...) or an OpenSees
        /// `modalProperties -file` report (then --damping or --rayleigh), with --shapes and
        /// --nodes.
        #[arg(long, value_name = "FILE")]
        modes: PathBuf,
        /// The mode-shape table (CSV: mode, node_id, phi_x, phi_y, phi_z), or one OpenSees
        /// `eigen N` Node recorder file per mode (`--shapes mode*.out`; `-dof 1 2 3` over the
        /// node table's nodes in its order, each named by its mode number).
        #[arg(long, value_name = "FILE", requires = "nodes", num_args = 1..)]
        shapes: Vec<PathBuf>,
        /// The deck node table (node id, chainage), any layout `simulate` reads.
        #[arg(long, value_name = "FILE")]
        nodes: Option<PathBuf>,
        /// Use the first N modes (default: all).
        #[arg(long, value_name = "N")]
        use_modes: Option<usize>,
        /// With a `modalProperties` report as --modes: the damping ratio of every mode.
        #[arg(long, value_name = "RATIO", conflicts_with = "rayleigh")]
        damping: Option<f64>,
        /// With a `modalProperties` report as --modes: the FE model's Rayleigh coefficients
        /// `a0,a1` (C = a0 M + a1 K), giving each mode's damping ratio.
        #[arg(long, value_name = "A0,A1")]
        rayleigh: Option<String>,
        /// Output time step [s] (default: the record's).
        #[arg(long)]
        dt: Option<f64>,
        /// Length [s] (default: the record's, and up to 5 s after its horizontal PGA where it ends sooner, so that the default window is whole; beyond the record the bridge vibrates freely).
        #[arg(long)]
        duration: Option<f64>,
        /// `exact` (for a record linear between samples) or `newmark-average` (as
        /// OpenSees steps, to reproduce its time histories).
        #[arg(long, default_value = "exact", value_parser = parse_integrator)]
        integrator: crate::modal::Integrator,
        /// Where to write the deck response (JSON); `-` for stdout.
        #[arg(long, default_value = "-")]
        out: PathBuf,
    },
    /// Print the service's OpenAPI 3.1 document (what `/openapi.json` serves and
    /// `openapi/openapi.json` holds).
    Openapi,
    /// Manage the service's API keys.
    Keys {
        #[command(subcommand)]
        command: KeysCommand,
    },
}

#[derive(Subcommand)]
enum KeysCommand {
    /// Create an API key and print it (its only line on stdout; it is stored hashed and
    /// cannot be shown again).
    Create {
        /// Directory of the service's embedded database.
        #[arg(long, env = "QUAKEDRIVE_DATA_DIR", default_value = "quakedrive-data")]
        data_dir: PathBuf,
        /// The service's database URL when it is not the embedded one.
        #[arg(long, env = "DATABASE_URL")]
        database_url: Option<String>,
        /// A name for the key (who or what uses it).
        #[arg(long)]
        name: String,
        /// The tenant its resources belong to (default: the name).
        #[arg(long)]
        tenant: Option<String>,
        /// When it stops working (RFC 3339, e.g. 2027-06-30T00:00:00Z; default: never).
        #[arg(long, conflicts_with = "expires_in_days")]
        expires_at: Option<String>,
        /// It stops working this many days from now.
        #[arg(long)]
        expires_in_days: Option<u32>,
        /// It may manage keys (the admin API, `/v1/keys`).
        #[arg(long)]
        admin: bool,
    },
    /// List the keys (never the keys themselves): id, name, tenant, admin, created,
    /// last used, expiry, revocation.
    List {
        /// Directory of the service's embedded database.
        #[arg(long, env = "QUAKEDRIVE_DATA_DIR", default_value = "quakedrive-data")]
        data_dir: PathBuf,
        /// The service's database URL when it is not the embedded one.
        #[arg(long, env = "DATABASE_URL")]
        database_url: Option<String>,
        /// As JSON lines rather than a table.
        #[arg(long)]
        json: bool,
    },
    /// Revoke a key by its id (from `keys list`): refused from the next request on.
    Revoke {
        /// Directory of the service's embedded database.
        #[arg(long, env = "QUAKEDRIVE_DATA_DIR", default_value = "quakedrive-data")]
        data_dir: PathBuf,
        /// The service's database URL when it is not the embedded one.
        #[arg(long, env = "DATABASE_URL")]
        database_url: Option<String>,
        /// The key's id.
        id: String,
    },
}

/// `quakedrive keys ...`.
fn keys(command: KeysCommand) -> Result<(), String> {
    let runtime = tokio::runtime::Runtime::new().map_err(|e| e.to_string())?;
    match command {
        KeysCommand::Create {
            data_dir,
            database_url,
            name,
            tenant,
            expires_at,
            expires_in_days,
            admin,
        } => {
            let expires_at = match (expires_at, expires_in_days) {
                (Some(t), _) => Some(t),
                (None, Some(days)) => Some(crate::service::store::rfc3339(
                    time::OffsetDateTime::now_utc() + time::Duration::days(i64::from(days)),
                )),
                (None, None) => None,
            };
            let new = crate::service::keys::new_key(
                &name,
                tenant.as_deref(),
                expires_at.as_deref(),
                admin,
            )?;
            let key = runtime.block_on(crate::service::create_key(
                &Database::from_settings(database_url, data_dir),
                &new,
            ))?;
            print_text(&key)?;
        }
        KeysCommand::List {
            data_dir,
            database_url,
            json,
        } => {
            let keys = runtime.block_on(crate::service::list_keys(&Database::from_settings(
                database_url,
                data_dir,
            )))?;
            let mut text = Vec::new();
            if json {
                for k in &keys {
                    text.push(serde_json::to_string(k).map_err(|e| e.to_string())?);
                }
            } else {
                text.push("id\tname\ttenant\tadmin\tcreated\tlast used\texpires\trevoked".into());
                let or_dash = |t: &Option<String>| t.clone().unwrap_or_else(|| "-".into());
                for k in &keys {
                    text.push(format!(
                        "{}\t{}\t{}\t{}\t{}\t{}\t{}\t{}",
                        k.id,
                        k.name,
                        k.tenant,
                        if k.admin { "yes" } else { "no" },
                        k.created_at,
                        or_dash(&k.last_used_at),
                        or_dash(&k.expires_at),
                        or_dash(&k.revoked_at)
                    ));
                }
            }
            print_text(&text.join("\n"))?;
        }
        KeysCommand::Revoke {
            data_dir,
            database_url,
            id,
        } => {
            let info = runtime.block_on(crate::service::revoke_key(
                &Database::from_settings(database_url, data_dir),
                &id,
            ))?;
            print_text(&format!(
                "revoked key {} ({}, tenant {}) at {}",
                info.id,
                info.name,
                info.tenant,
                info.revoked_at.unwrap_or_default()
            ))?;
        }
    }
    Ok(())
}

/// Where the ground motion comes from.
#[derive(Args)]
struct GroundFlags {
    /// Record files (PEER .AT2, K-NET/KiK-net, COSMOS, DMG V2, text, CSV, JSON); the
    /// components of all files are numbered #1, #2, ... in order.
    #[arg(long, num_args = 1.., required = true, value_name = "FILE")]
    ground: Vec<PathBuf>,
    /// Format of the record files (default: detected from the content).
    #[arg(long, value_parser = parse_format)]
    ground_format: Option<MotionFormat>,
    /// Units of the record values when the files do not state them: g, gal, m/s2.
    #[arg(long, value_parser = parse_units)]
    ground_units: Option<AccelUnits>,
    /// Sample interval [s] of one-column text records.
    #[arg(long)]
    ground_dt: Option<f64>,
    /// Which component feeds which deck axis: X (along the deck), Y (lateral), Z
    /// (vertical), e.g. `X=EW,Y=NS,Z=UD`, `Y=#1,Z=0.667*#1`, `...,rot=30`. Required for
    /// records with more than one component.
    #[arg(long)]
    axes: Option<AxisMap>,
}

impl From<GroundFlags> for GroundArgs {
    fn from(flags: GroundFlags) -> GroundArgs {
        GroundArgs {
            files: flags.ground,
            format: flags.ground_format,
            units: flags.ground_units,
            dt_s: flags.ground_dt,
            axes: flags.axes,
        }
    }
}

/// The scenario and the solver settings.
#[derive(Args)]
struct RunArgs {
    /// car, bus, truck, or a vehicle JSON file: every parameter (as `presets` prints
    /// them), `{"name", "base", "params"}` as `POST /v1/vehicles` takes, or a list with
    /// one picked as FILE#NAME (`quakedrive presets > v.json`, then `v.json#bus`).
    #[arg(long, default_value = "car")]
    vehicle: String,
    /// Intended speed [m/s], 0 to 40.
    #[arg(long, default_value_t = 20.0)]
    speed: f64,
    /// Origin chainage of the centre of gravity [m].
    #[arg(long, default_value_t = 0.0, conflicts_with = "origin_node")]
    origin: f64,
    /// Origin as a deck node number (1 = lowest chainage) instead of a chainage.
    #[arg(long)]
    origin_node: Option<usize>,
    /// Travel towards decreasing chainage.
    #[arg(long)]
    reverse: bool,
    /// Lateral position of the lane centre on the deck, +Y [m].
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    lane_offset: f64,
    /// Record time [s] at which the vehicle is at its origin.
    #[arg(long, default_value_t = 0.0)]
    start_time: f64,
    /// Length of the run [s] (default: to the end of the records; on a bridge, of the deck response, beyond which a run may not go).
    #[arg(long)]
    duration: Option<f64>,
    /// Length [s] of the summary window after the ground motion's PGA.
    #[arg(long, default_value_t = 5.0)]
    window: f64,
    /// The ground motion components whose peak anchors the window: `horizontal` (X and
    /// Y, the default), `any`, `x`, `y` or `z`.
    #[arg(long, default_value = "horizontal", value_parser = parse_pga_component)]
    window_anchor: crate::sim::PgaComponent,
    /// Explicit summary window start, record time [s] (with --window-end).
    #[arg(long, requires = "window_end")]
    window_start: Option<f64>,
    /// Explicit summary window end, record time [s].
    #[arg(long, requires = "window_start")]
    window_end: Option<f64>,
    /// Time step [s].
    #[arg(long, default_value_t = SolverOptions::default().dt_s)]
    dt: f64,
    /// Low-speed slip regularisation [m/s] (see docs/model.md).
    #[arg(long, default_value_t = SolverOptions::default().low_speed_m_s)]
    low_speed: f64,
    /// Steps per --dt for a vehicle at rest (stick-slip friction).
    #[arg(long, default_value_t = SolverOptions::default().rest_substeps)]
    rest_substeps: usize,
    /// Also write time histories as CSV to this file.
    #[arg(long)]
    history_csv: Option<PathBuf>,
    /// Keep every n-th step in the time histories.
    #[arg(long, default_value_t = 10)]
    decimation: usize,
    /// Channels of the time histories, comma-separated (default: all; see docs).
    #[arg(long, value_delimiter = ',')]
    channels: Vec<String>,
    /// Also give the intensity measures (PGA, Arias, JMA intensity, SI ...) of the
    /// excitation the vehicle actually felt, under `felt_intensity`.
    #[arg(long)]
    felt_measures: bool,
}

fn parse_selector(text: &str) -> Result<Selector, String> {
    let text = text.trim();
    match text.strip_prefix('#') {
        Some(n) => match n.parse::<usize>() {
            Ok(i) if i >= 1 => Ok(Selector::Index(i)),
            _ => Err(format!("`{text}`: component numbers start at #1")),
        },
        None if text.is_empty() => Err("empty component name".into()),
        None => Ok(Selector::Name(text.to_owned())),
    }
}

fn parse_units(text: &str) -> Result<AccelUnits, String> {
    AccelUnits::parse(text)
        .ok_or_else(|| format!("`{text}`: units must be g, gal (cm/s^2) or m/s2"))
}

/// Writes `text` to `out`, or to stdout for `-`.
fn write_out(out: &Path, text: &str) -> Result<(), String> {
    if out.as_os_str() == "-" {
        print_text(text)
    } else {
        std::fs::write(out, text).map_err(|e| format!("{}: {e}", out.display()))
    }
}

fn parse_integrator(text: &str) -> Result<crate::modal::Integrator, String> {
    match text {
        "exact" => Ok(crate::modal::Integrator::Exact),
        "newmark-average" | "newmark_average" => Ok(crate::modal::Integrator::NewmarkAverage),
        other => Err(format!("`{other}`: give `exact` or `newmark-average`")),
    }
}

fn parse_pga_component(text: &str) -> Result<crate::sim::PgaComponent, String> {
    use crate::sim::PgaComponent;
    match text {
        "horizontal" => Ok(PgaComponent::Horizontal),
        "any" => Ok(PgaComponent::Any),
        "x" => Ok(PgaComponent::X),
        "y" => Ok(PgaComponent::Y),
        "z" => Ok(PgaComponent::Z),
        other => Err(format!(
            "`{other}`: give `horizontal`, `any`, `x`, `y` or `z`"
        )),
    }
}

fn parse_format(text: &str) -> Result<MotionFormat, String> {
    MotionFormat::parse(text)
}

/// `--vehicle`: a preset's name, or a vehicle document (`input::vehicle`: every
/// parameter, the service's `{"name", "base", "params"}`, or a list such as `presets`
/// prints, one picked as `FILE#NAME`).
fn vehicle_from_arg(arg: &str) -> Result<VehicleParams, String> {
    if let Some(p) = Preset::from_name(arg) {
        return Ok(VehicleParams::preset(p));
    }
    let (path, pick) = match arg.rsplit_once('#') {
        Some((path, name)) if !std::path::Path::new(arg).exists() => (path, Some(name)),
        _ => (arg, None),
    };
    let bytes = load::read_file(std::path::Path::new(path)).map_err(|e| {
        format!("--vehicle: `{arg}` is not car, bus or truck, and not a readable file ({e})")
    })?;
    let document: serde_json::Value = serde_json::from_slice(&bytes)
        .map_err(|e| format!("{path}: not a vehicle JSON document: {e}"))?;
    let presets = |name: &str| Preset::from_name(name).map(VehicleParams::preset);
    crate::input::vehicle::read(&document, pick, &presets).map_err(|e| format!("{path}{e}"))
}

impl RunArgs {
    fn scenario(&self) -> Result<Scenario, String> {
        let origin = self
            .origin_node
            .map_or(Origin::ChainageM(self.origin), Origin::DeckNode);
        let mut scenario = Scenario::new(vehicle_from_arg(&self.vehicle)?, origin, self.speed);
        if self.reverse {
            scenario.travel = Travel::DecreasingChainage;
        }
        scenario.lane_offset_m = self.lane_offset;
        scenario.start_time_s = self.start_time;
        scenario.duration_s = self.duration;
        scenario.window = match (self.window_start, self.window_end) {
            (Some(start_s), Some(end_s)) => SummaryWindow::Explicit { start_s, end_s },
            _ => SummaryWindow::AfterGroundPga {
                duration_s: self.window,
                component: self.window_anchor,
            },
        };
        Ok(scenario)
    }

    fn options(&self) -> SolverOptions {
        SolverOptions {
            dt_s: self.dt,
            low_speed_m_s: self.low_speed,
            rest_substeps: self.rest_substeps,
        }
    }

    fn history(&self) -> Result<Option<HistoryRequest>, String> {
        if self.history_csv.is_none() {
            return Ok(None);
        }
        if self.decimation == 0 {
            return Err("--decimation must be at least 1".into());
        }
        let channels = if self.channels.is_empty() {
            Channel::ALL.to_vec()
        } else {
            self.channels
                .iter()
                .map(|name| {
                    Channel::from_name(name.trim()).ok_or_else(|| {
                        let all: Vec<&str> = Channel::ALL.iter().map(|c| c.name()).collect();
                        format!(
                            "--channels: no channel `{name}`; the channels are {}",
                            all.join(", ")
                        )
                    })
                })
                .collect::<Result<_, _>>()?
        };
        Ok(Some(HistoryRequest {
            decimation: self.decimation,
            channels,
        }))
    }

    /// Runs the scenario in `field`, writes the histories if asked, prints the summary.
    fn run_in(&self, field: &ExcitationField) -> Result<(), String> {
        let scenario = self.scenario()?;
        let history = self.history()?;
        let out = simulate(field, &scenario, &self.options(), history.as_ref())
            .map_err(|e| e.to_string())?;
        if let Some(path) = &self.history_csv {
            std::fs::write(path, out.history.to_csv())
                .map_err(|e| format!("{}: {e}", path.display()))?;
        }
        let felt_intensity = if self.felt_measures {
            // The same (deterministic) run again, keeping the felt excitation at every step.
            let felt = HistoryRequest {
                decimation: 1,
                channels: vec![
                    Channel::FeltAccelX,
                    Channel::FeltAccelY,
                    Channel::FeltAccelZ,
                ],
            };
            let run = simulate(field, &scenario, &self.options(), Some(&felt))
                .map_err(|e| e.to_string())?;
            Some(crate::input::describe::measure_felt(&run.history)?)
        } else {
            None
        };
        print_json(&SummaryOut {
            summary: out.summary,
            felt_intensity,
        })
    }
}

/// What `simulate` and `demo` print: the risk summary, and on request the measures of
/// the felt excitation.
#[derive(serde::Serialize)]
struct SummaryOut {
    #[serde(flatten)]
    summary: crate::sim::RiskSummary,
    #[serde(skip_serializing_if = "Option::is_none")]
    felt_intensity: Option<crate::measures::RecordMeasures>,
}

fn print_json<T: serde::Serialize>(value: &T) -> Result<(), String> {
    let text = serde_json::to_string_pretty(value).map_err(|e| e.to_string())?;
    print_text(&text)
}

/// Writes `text` and a newline to stdout. A reader that stopped early (`| head`) is not
/// an error: the command ends quietly, as command-line tools do on SIGPIPE (Rust ignores
/// the signal, so the write fails instead, and `println!` would panic).
fn print_text(text: &str) -> Result<(), String> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match writeln!(out, "{text}").and_then(|()| out.flush()) {
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => other.map_err(|e| format!("stdout: {e}")),
    }
}

fn run(cli: Cli) -> Result<(), String> {
    match cli.command {
        Command::Presets => {
            let presets: Vec<VehicleParams> =
                Preset::ALL.into_iter().map(VehicleParams::preset).collect();
            print_json(&presets)
        }
        Command::Demo { run } => run.run_in(&example_field()),
        Command::ExampleFiles { dir } => {
            std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
            let mut written = Vec::new();
            for (name, text) in crate::example::files::example_files()? {
                let at = dir.join(name);
                std::fs::write(&at, text).map_err(|e| format!("{}: {e}", at.display()))?;
                written.push(at.display().to_string());
            }
            print_text(&written.join("\n"))
        }
        Command::Study {
            file,
            out,
            svg_dir,
            png,
        } => {
            use std::io::IsTerminal;
            let format = if png {
                crate::plot::Format::Png
            } else {
                crate::plot::Format::Svg
            };
            let text = study::run_study_file(
                &file,
                std::io::stderr().is_terminal(),
                svg_dir.as_deref(),
                format,
            )?;
            match out {
                Some(path) => std::fs::write(&path, text + "\n")
                    .map_err(|e| format!("{}: {e}", path.display())),
                None => print_text(&text),
            }
        }
        Command::Openapi => print_text(crate::service::api::document_json().trim_end()),
        Command::Keys { command } => keys(command),
        Command::Serve(args) => {
            let ServeArgs {
                listen,
                data_dir,
                database_url,
                workers,
                queue_depth,
                upload_limit_mib,
                allow_anonymous,
                cors_origins,
                request_timeout_s,
                max_requests,
                header_timeout_s,
                max_connections,
                max_connections_per_ip,
                max_uploads,
                min_upload_rate_kib_s,
                shutdown_grace_s,
                log_json,
                scale_out,
                webhooks,
            } = args;
            let filter = tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
            // Colours only on a terminal: not in the journal, a log file or a pipe.
            let logs = tracing_subscriber::fmt()
                .with_env_filter(filter)
                .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
                .with_writer(std::io::stderr);
            if log_json {
                logs.json().init();
            } else {
                logs.init();
            }
            let workers = workers
                .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
            let settings = crate::service::Settings {
                listen,
                database: Database::from_settings(database_url, data_dir),
                workers,
                queue_depth,
                upload_limit_bytes: upload_limit_mib.saturating_mul(1024 * 1024),
                allow_anonymous,
                cors_origins,
                request_timeout_s,
                max_requests,
                connections: {
                    use crate::service::http::serve::ConnectionLimits;
                    let max_connections = max_connections
                        .unwrap_or_else(ConnectionLimits::default_max_connections)
                        .max(1);
                    ConnectionLimits {
                        header_timeout: std::time::Duration::from_secs(header_timeout_s.max(1)),
                        max_connections,
                        max_connections_per_ip: max_connections_per_ip
                            .unwrap_or(max_connections / 2)
                            .clamp(1, max_connections),
                    }
                },
                max_uploads,
                min_upload_bytes_per_s: min_upload_rate_kib_s.saturating_mul(1024),
                shutdown_grace_s,
                role: scale_out.role,
                lease_s: scale_out.lease_s,
                max_attempts: scale_out.max_attempts,
                shard_runs: scale_out.shard_runs,
                poll_s: scale_out.poll_s,
                db_max_connections: scale_out.db_max_connections,
                simd: crate::service::simd_choice(&scale_out.simd)?,
                webhooks: webhooks.settings()?,
            };
            let runtime = tokio::runtime::Runtime::new().map_err(|e| e.to_string())?;
            runtime.block_on(crate::service::run(settings))
        }
        Command::Motion {
            files,
            format,
            units,
            dt,
            components,
            periods,
            damping,
        } => {
            let options = ReadOptions {
                format,
                units,
                dt_s: dt,
            };
            let records = load::read_records(&files, &options)?;
            let periods = (!periods.is_empty()).then_some(periods);
            print_json(&crate::input::describe::measure(
                &records,
                &components,
                periods,
                damping,
            )?)
        }
        Command::Synth { spec, out } => {
            let parsed: crate::synth::SyntheticSpec = load::read_json_file(&spec)?;
            let motion = crate::synth::synthesize(&parsed).map_err(|e| e.to_string())?;
            for note in &motion.notes {
                eprintln!("note: {note}");
            }
            let [x, y, z] = &motion.accel_m_s2;
            let text =
                serde_json::json!({"dt_s": motion.dt_s, "units": "m/s2", "x": x, "y": y, "z": z})
                    .to_string();
            write_out(&out, &text)
        }
        Command::Viaduct {
            spec,
            out,
            nodes_out,
            spec_out,
        } => {
            let parsed = if spec.as_os_str() == "example" {
                crate::example::viaduct::viaduct_spec()
            } else {
                load::read_json_file(&spec)?
            };
            if let Some(path) = spec_out {
                let text = serde_json::to_string_pretty(&parsed).map_err(|e| e.to_string())?;
                std::fs::write(&path, text + "\n")
                    .map_err(|e| format!("{}: {e}", path.display()))?;
            }
            let viaduct = crate::viaduct::build(&parsed).map_err(|e| e.to_string())?;
            eprintln!(
                "note: {}",
                serde_json::to_string(&viaduct.report).unwrap_or_default()
            );
            for warning in viaduct.model.warnings(None, [true; 3]) {
                eprintln!("warning: {warning}");
            }
            if let Some(path) = nodes_out {
                let table = crate::input::bridge::write_node_table(&viaduct.model.nodes);
                std::fs::write(&path, table).map_err(|e| format!("{}: {e}", path.display()))?;
            }
            let text = serde_json::to_string(&viaduct.model).map_err(|e| e.to_string())?;
            write_out(&out, &text)
        }
        Command::DeckResponse {
            ground,
            modes,
            shapes,
            nodes,
            use_modes,
            damping,
            rayleigh,
            dt,
            duration,
            integrator,
            out,
        } => {
            let ground = GroundArgs::from(ground);
            let damping = crate::input::modal_report::damping_from(damping, rayleigh.as_deref())?;
            let model = load::read_modal_model(&modes, &shapes, nodes.as_deref(), damping)?;
            let motion = load::load_ground(&ground)?;
            let options = crate::modal::ModalOptions {
                dt_s: dt,
                duration_s: Some(duration.unwrap_or_else(|| {
                    crate::sim::SummaryWindow::default_deck_duration_s(&motion)
                })),
                modes: use_modes,
                integrator,
            };
            let components = [
                motion.component(0),
                motion.component(1),
                motion.component(2),
            ];
            let response = crate::modal::deck_response(&model, motion.dt_s(), components, &options)
                .map_err(|e| e.to_string())?;
            for note in &response.notes {
                eprintln!("note: {note}");
            }
            let text = crate::input::bridge::write_json(&response);
            write_out(&out, &text)
        }
        Command::Simulate {
            ground,
            bridge,
            bridge_format,
            recorders,
            relative,
            bridge_units,
            mismatch,
            run,
        } => {
            let ground = GroundArgs::from(ground);
            let bridge = (!bridge.is_empty()).then_some(BridgeArgs {
                files: bridge,
                options: DeckFileOptions {
                    format: bridge_format,
                    recorders,
                    relative,
                    units: bridge_units,
                },
                mismatch,
            });
            let loaded = load_field(&ground, bridge.as_ref())?;
            for note in &loaded.notes {
                eprintln!("note: {note}");
            }
            let axes = ["X", "Y", "Z"];
            for (axis, source) in axes.iter().zip(&loaded.mapping.sources) {
                eprintln!(
                    "note: deck {axis} <- {}",
                    source.as_deref().unwrap_or("no motion")
                );
            }
            run.run_in(&loaded.field)
        }
    }
}

/// Parses the command line, runs the command, and maps errors to exit code 1 with the
/// message on stderr (2 for usage errors, from clap).
pub fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
