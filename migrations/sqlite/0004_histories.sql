-- Time histories of runs, when the job asked for them: the record times and the chosen
-- channels as little-endian f64 blobs.
CREATE TABLE run_histories (
    job_id TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    run_index INTEGER NOT NULL,
    -- Channel names, as JSON, in the order of the blob after the times.
    channels TEXT NOT NULL,
    samples INTEGER NOT NULL,
    data BLOB NOT NULL,
    PRIMARY KEY (job_id, run_index)
);
