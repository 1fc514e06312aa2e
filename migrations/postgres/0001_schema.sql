-- The PostgreSQL schema: the same tables as migrations/sqlite/0001..0004, created at once
-- (PostgreSQL support arrived after those). The two folders are separate migration
-- histories; a change to the schema adds a file to each. Never edit an applied migration.
--
-- Integers are BIGINT and flags BIGINT 0/1, as in SQLite, so one set of statements serves
-- both engines. Times are RFC 3339 text in UTC with a fixed number of digits, so that text
-- order is time order.

CREATE TABLE api_keys (
    id TEXT PRIMARY KEY NOT NULL,
    name TEXT NOT NULL,
    tenant TEXT NOT NULL,
    key_sha256 TEXT NOT NULL UNIQUE,
    created_at TEXT NOT NULL
);

-- Uploaded inputs. Arrays are stored as binary (see src/service/inputs.rs), not JSON text.
CREATE TABLE ground_motions (
    id TEXT PRIMARY KEY NOT NULL,
    name TEXT NOT NULL,
    created_at TEXT NOT NULL,
    -- What was read and how (files, formats, metadata, axis mapping, notes), as JSON.
    source TEXT NOT NULL,
    dt_s DOUBLE PRECISION NOT NULL,
    samples BIGINT NOT NULL,
    -- X, then Y, then Z, `samples` values each.
    data BYTEA NOT NULL,
    -- Intensity measures, as JSON.
    measures TEXT NOT NULL,
    tenant TEXT NOT NULL DEFAULT ''
);

CREATE INDEX ground_motions_tenant ON ground_motions (tenant, created_at, id);

CREATE TABLE bridge_responses (
    id TEXT PRIMARY KEY NOT NULL,
    name TEXT NOT NULL,
    created_at TEXT NOT NULL,
    ground_motion_id TEXT NOT NULL REFERENCES ground_motions (id),
    -- Deck nodes (ids and chainages) and what the readers noted, as JSON.
    source TEXT NOT NULL,
    dt_s DOUBLE PRECISION NOT NULL,
    steps BIGINT NOT NULL,
    nodes BIGINT NOT NULL,
    -- X, Y, Z (and the torsion when `has_torsion`), steps x nodes values each, absolute.
    data BYTEA NOT NULL,
    has_torsion BIGINT NOT NULL,
    tenant TEXT NOT NULL DEFAULT ''
);

CREATE TABLE jobs (
    id TEXT PRIMARY KEY NOT NULL,
    state TEXT NOT NULL CHECK (state IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
    -- The accepted request, as JSON: what the worker runs.
    request TEXT NOT NULL,
    idempotency_key TEXT UNIQUE,
    created_at TEXT NOT NULL,
    started_at TEXT,
    finished_at TEXT,
    attempts BIGINT NOT NULL DEFAULT 0,
    runs_total BIGINT NOT NULL,
    runs_done BIGINT NOT NULL DEFAULT 0,
    cancel_requested BIGINT NOT NULL DEFAULT 0,
    error TEXT,
    ground_motion_id TEXT REFERENCES ground_motions (id),
    bridge_response_id TEXT REFERENCES bridge_responses (id),
    tenant TEXT NOT NULL DEFAULT ''
);

CREATE INDEX jobs_queued ON jobs (state, created_at);

-- One row per vehicle run of a job (a job run twice after a crash rewrites the same rows
-- with the same deterministic results).
CREATE TABLE run_results (
    job_id TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    run_index BIGINT NOT NULL,
    summary TEXT NOT NULL,
    PRIMARY KEY (job_id, run_index)
);

-- Time histories of runs, when the job asked for them.
CREATE TABLE run_histories (
    job_id TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    run_index BIGINT NOT NULL,
    -- Channel names, as JSON, in the order of the blob after the times.
    channels TEXT NOT NULL,
    samples BIGINT NOT NULL,
    data BYTEA NOT NULL,
    PRIMARY KEY (job_id, run_index)
);
