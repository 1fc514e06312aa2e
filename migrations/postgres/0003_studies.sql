-- Jobs are simulations (a few vehicle runs in one field) or studies (many runs, in
-- parallel, over several fields and PGA levels). Both keep one run_results row per run.
ALTER TABLE jobs ADD COLUMN kind TEXT NOT NULL DEFAULT 'simulation' CHECK (kind IN ('simulation', 'study'));

-- Every stored input a job uses (a study may use several), so that an input in use by a
-- queued or running job cannot be deleted.
CREATE TABLE job_inputs (
    job_id TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    ground_motion_id TEXT NOT NULL,
    bridge_response_id TEXT
);

CREATE INDEX job_inputs_ground_motion ON job_inputs (ground_motion_id);
