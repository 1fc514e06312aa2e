-- Simulation jobs and their results. Never edit an applied migration: add a new one.
CREATE TABLE jobs (
    id TEXT PRIMARY KEY NOT NULL,
    state TEXT NOT NULL CHECK (state IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
    -- The accepted request, as JSON: what the worker runs.
    request TEXT NOT NULL,
    idempotency_key TEXT UNIQUE,
    created_at TEXT NOT NULL,
    started_at TEXT,
    finished_at TEXT,
    attempts INTEGER NOT NULL DEFAULT 0,
    runs_total INTEGER NOT NULL,
    runs_done INTEGER NOT NULL DEFAULT 0,
    cancel_requested INTEGER NOT NULL DEFAULT 0,
    error TEXT
);

CREATE INDEX jobs_queued ON jobs (state, created_at);

-- One row per vehicle run of a job, written once (a job run twice after a crash
-- rewrites the same rows with the same deterministic results).
CREATE TABLE run_results (
    job_id TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    run_index INTEGER NOT NULL,
    summary TEXT NOT NULL,
    PRIMARY KEY (job_id, run_index)
);
