-- Modal bridge models: a bridge (its deck node table, in bridges) described by its natural
-- modes, from which deck responses to any stored ground motion are computed.
CREATE TABLE bridge_models (
    id TEXT PRIMARY KEY NOT NULL,
    tenant TEXT NOT NULL,
    name TEXT NOT NULL,
    created_at TEXT NOT NULL,
    bridge_id TEXT NOT NULL REFERENCES bridges (id),
    modes INTEGER NOT NULL,
    nodes INTEGER NOT NULL,
    total_mass_kg REAL,
    -- The model (src/modal: nodes, modes, total mass) as zstd-compressed JSON.
    model BLOB NOT NULL
);

CREATE INDEX bridge_models_tenant ON bridge_models (tenant, created_at, id);
