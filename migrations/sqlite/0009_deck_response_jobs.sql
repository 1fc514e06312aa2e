-- Deck responses of bridge models are computed as jobs: a third job kind. SQLite cannot
-- alter a column's CHECK, so the column is replaced (DROP COLUMN keeps every row and the
-- foreign keys that point at jobs).
ALTER TABLE jobs ADD COLUMN job_kind TEXT NOT NULL DEFAULT 'simulation'
    CHECK (job_kind IN ('simulation', 'study', 'deck_response'));
UPDATE jobs SET job_kind = kind;
ALTER TABLE jobs DROP COLUMN kind;
ALTER TABLE jobs RENAME COLUMN job_kind TO kind;
