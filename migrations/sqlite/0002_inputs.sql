-- Uploaded inputs. Arrays are stored as little-endian f64 blobs, not JSON text.
CREATE TABLE ground_motions (
    id TEXT PRIMARY KEY NOT NULL,
    name TEXT NOT NULL,
    created_at TEXT NOT NULL,
    -- What was read and how (files, formats, metadata, axis mapping, notes), as JSON.
    source TEXT NOT NULL,
    dt_s REAL NOT NULL,
    samples INTEGER NOT NULL,
    -- X, then Y, then Z, `samples` values each.
    data BLOB NOT NULL,
    -- Intensity measures, as JSON.
    measures TEXT NOT NULL
);

CREATE TABLE bridge_responses (
    id TEXT PRIMARY KEY NOT NULL,
    name TEXT NOT NULL,
    created_at TEXT NOT NULL,
    ground_motion_id TEXT NOT NULL REFERENCES ground_motions (id),
    -- Deck nodes (ids and chainages) and what the readers noted, as JSON.
    source TEXT NOT NULL,
    dt_s REAL NOT NULL,
    steps INTEGER NOT NULL,
    nodes INTEGER NOT NULL,
    -- X, Y, Z (and the torsion when `has_torsion`), steps x nodes values each, absolute.
    data BLOB NOT NULL,
    has_torsion INTEGER NOT NULL
);

ALTER TABLE jobs ADD COLUMN ground_motion_id TEXT REFERENCES ground_motions (id);
ALTER TABLE jobs ADD COLUMN bridge_response_id TEXT REFERENCES bridge_responses (id);
