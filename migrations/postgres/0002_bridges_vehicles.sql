-- Bridges (a deck node table, reused by their responses) and custom vehicles.
CREATE TABLE bridges (
    id TEXT PRIMARY KEY NOT NULL,
    tenant TEXT NOT NULL,
    name TEXT NOT NULL,
    created_at TEXT NOT NULL,
    -- The node table as uploaded (any layout the node-table reader knows) and its name.
    table_file TEXT NOT NULL,
    node_table TEXT NOT NULL,
    nodes BIGINT NOT NULL,
    length_m DOUBLE PRECISION NOT NULL
);

CREATE INDEX bridges_tenant ON bridges (tenant, created_at, id);

ALTER TABLE bridge_responses ADD COLUMN bridge_id TEXT REFERENCES bridges (id);

CREATE TABLE vehicles (
    id TEXT PRIMARY KEY NOT NULL,
    tenant TEXT NOT NULL,
    name TEXT NOT NULL,
    created_at TEXT NOT NULL,
    -- Every parameter, as `GET /v1/vehicles` shows them (JSON).
    params TEXT NOT NULL,
    UNIQUE (tenant, name)
);
