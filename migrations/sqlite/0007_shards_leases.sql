-- Scale-out: work is claimed in shards (a simulation is one shard, a study many), each
-- held by a worker under a lease that its heartbeat renews. A shard whose lease expired
-- (its worker was killed or its machine lost) is claimed again by another worker.
-- Lease times are milliseconds since 1970 on the database's clock, so that workers on
-- machines with skewed clocks agree.
CREATE TABLE workers (
    id TEXT PRIMARY KEY NOT NULL,
    host TEXT NOT NULL,
    pid INTEGER NOT NULL,
    started_at TEXT NOT NULL,
    heartbeat_ms INTEGER NOT NULL,
    solver_threads INTEGER NOT NULL
);

CREATE TABLE shards (
    id INTEGER PRIMARY KEY AUTOINCREMENT,
    job_id TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    shard_index INTEGER NOT NULL,
    -- The runs [first_run, end_run) of the job.
    first_run INTEGER NOT NULL,
    end_run INTEGER NOT NULL,
    state TEXT NOT NULL CHECK (state IN ('queued', 'running', 'done', 'failed', 'cancelled')),
    attempts INTEGER NOT NULL DEFAULT 0,
    -- The worker holding (or that last held) it, and until when.
    worker_id TEXT,
    lease_expires_ms INTEGER,
    error TEXT,
    UNIQUE (job_id, shard_index)
);

-- The claim walks the claimable shards in id order (the oldest first); finished ones
-- leave this index.
CREATE INDEX shards_claimable ON shards (id) WHERE state IN ('queued', 'running');
CREATE INDEX shards_worker ON shards (worker_id, state);

-- Jobs waiting or interrupted by the upgrade become one shard each, queued.
INSERT INTO shards (job_id, shard_index, first_run, end_run, state)
    SELECT id, 0, 0, runs_total, 'queued' FROM jobs
    WHERE state IN ('queued', 'running') ORDER BY created_at, id;
UPDATE jobs SET state = 'queued' WHERE state = 'running';
