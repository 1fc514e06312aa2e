-- API keys (stored as SHA-256 hashes) and the tenant every resource belongs to.
CREATE TABLE api_keys (
    id TEXT PRIMARY KEY NOT NULL,
    name TEXT NOT NULL,
    tenant TEXT NOT NULL,
    key_sha256 TEXT NOT NULL UNIQUE,
    created_at TEXT NOT NULL
);

ALTER TABLE jobs ADD COLUMN tenant TEXT NOT NULL DEFAULT '';
ALTER TABLE ground_motions ADD COLUMN tenant TEXT NOT NULL DEFAULT '';
ALTER TABLE bridge_responses ADD COLUMN tenant TEXT NOT NULL DEFAULT '';

CREATE INDEX ground_motions_tenant ON ground_motions (tenant, created_at, id);
