-- Every collection is listed by tenant in creation order (cursor paging).
CREATE INDEX jobs_tenant ON jobs (tenant, kind, created_at, id);
CREATE INDEX bridge_responses_tenant ON bridge_responses (tenant, created_at, id);
-- API keys as users manage them: an expiry, a revocation, the last use, and whether the
-- key may manage keys (the admin API).
ALTER TABLE api_keys ADD COLUMN expires_at TEXT;
ALTER TABLE api_keys ADD COLUMN revoked_at TEXT;
ALTER TABLE api_keys ADD COLUMN last_used_at TEXT;
ALTER TABLE api_keys ADD COLUMN admin INTEGER NOT NULL DEFAULT 0;
