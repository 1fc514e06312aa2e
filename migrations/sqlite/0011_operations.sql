-- Operations: bridges in service with their traffic, earthquake events assessed as jobs
-- (a fourth job kind), the tenant's closure policy, the tenant's feed of what happened
-- (read by webhooks and the event stream) and webhook subscriptions with their durable
-- deliveries. Same as migrations/postgres/0008.
DROP INDEX jobs_tenant;
ALTER TABLE jobs ADD COLUMN job_kind TEXT NOT NULL DEFAULT 'simulation'
    CHECK (job_kind IN ('simulation', 'study', 'deck_response', 'event'));
UPDATE jobs SET job_kind = kind;
ALTER TABLE jobs DROP COLUMN kind;
ALTER TABLE jobs RENAME COLUMN job_kind TO kind;
CREATE INDEX jobs_tenant ON jobs (tenant, kind, created_at, id);

-- A bridge in service: what assessing it needs without an FE run.
CREATE TABLE bridge_service (
    bridge_id TEXT PRIMARY KEY NOT NULL REFERENCES bridges (id),
    tenant TEXT NOT NULL,
    bridge_model_id TEXT NOT NULL REFERENCES bridge_models (id),
    -- The named supports [{name, node, chainage_m}] by increasing chainage, as JSON.
    supports TEXT NOT NULL,
    station TEXT,
    lane_width_m REAL NOT NULL,
    in_service INTEGER NOT NULL,
    updated_at TEXT NOT NULL
);

CREATE INDEX bridge_service_tenant ON bridge_service (tenant, in_service, bridge_id);

-- Traffic snapshots: each PUT is a new row; the newest is the one in force.
CREATE TABLE traffic_snapshots (
    id TEXT PRIMARY KEY NOT NULL,
    tenant TEXT NOT NULL,
    bridge_id TEXT NOT NULL REFERENCES bridges (id) ON DELETE CASCADE,
    created_at TEXT NOT NULL,
    vehicles INTEGER NOT NULL,
    -- The vehicles as given (JSON).
    snapshot TEXT NOT NULL
);

CREATE INDEX traffic_snapshots_bridge ON traffic_snapshots (bridge_id, created_at);

-- Each bridge's advice from each assessed event; the one of the latest origin time is
-- in force.
CREATE TABLE bridge_advice (
    bridge_id TEXT NOT NULL REFERENCES bridges (id) ON DELETE CASCADE,
    event_id TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    tenant TEXT NOT NULL,
    origin_time TEXT NOT NULL,
    level TEXT NOT NULL,
    -- The bridge's assessment (advice, reasons, sections, top vehicles), as JSON.
    advice TEXT NOT NULL,
    PRIMARY KEY (bridge_id, event_id)
);

CREATE INDEX bridge_advice_latest ON bridge_advice (bridge_id, origin_time);

-- A tenant's closure policy (absent: the documented default).
CREATE TABLE policies (
    tenant TEXT PRIMARY KEY NOT NULL,
    policy TEXT NOT NULL,
    updated_at TEXT NOT NULL
);

-- What happened, per tenant, in order: `seq` orders the event stream, `id` is the
-- webhook-id, `payload` the exact bytes every delivery sends.
CREATE TABLE feed (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    id TEXT NOT NULL UNIQUE,
    tenant TEXT NOT NULL,
    type TEXT NOT NULL,
    payload TEXT NOT NULL,
    dedupe_key TEXT NOT NULL,
    created_at TEXT NOT NULL,
    UNIQUE (tenant, dedupe_key)
);

CREATE INDEX feed_tenant ON feed (tenant, seq);

CREATE TABLE webhook_subscriptions (
    id TEXT PRIMARY KEY NOT NULL,
    tenant TEXT NOT NULL,
    url TEXT NOT NULL,
    description TEXT,
    -- The event types delivered, as a JSON array.
    event_types TEXT NOT NULL,
    secret TEXT NOT NULL,
    -- Secrets replaced by a rotation that still sign until they expire:
    -- [{"secret", "expires_ms"}], as JSON.
    old_secrets TEXT NOT NULL,
    created_at TEXT NOT NULL,
    disabled INTEGER NOT NULL DEFAULT 0
);

CREATE INDEX webhook_subscriptions_tenant ON webhook_subscriptions (tenant, created_at, id);

-- The outbox: one row per feed entry and subscription, written in the transaction that
-- writes the feed entry; delivered at least once.
CREATE TABLE webhook_deliveries (
    id TEXT PRIMARY KEY NOT NULL,
    tenant TEXT NOT NULL,
    feed_id TEXT NOT NULL REFERENCES feed (id),
    subscription_id TEXT NOT NULL REFERENCES webhook_subscriptions (id) ON DELETE CASCADE,
    state TEXT NOT NULL CHECK (state IN ('pending', 'in_flight', 'succeeded', 'failed')),
    attempts INTEGER NOT NULL DEFAULT 0,
    next_attempt_ms INTEGER NOT NULL,
    lease_expires_ms INTEGER,
    -- Whether the next attempt was asked for by hand (a redelivery).
    manual INTEGER NOT NULL DEFAULT 0,
    last_status INTEGER,
    last_error TEXT,
    created_at TEXT NOT NULL,
    completed_at TEXT,
    UNIQUE (subscription_id, feed_id)
);

CREATE INDEX webhook_deliveries_due ON webhook_deliveries (next_attempt_ms) WHERE state IN ('pending', 'in_flight');
CREATE INDEX webhook_deliveries_subscription ON webhook_deliveries (subscription_id, created_at, id);

CREATE TABLE webhook_attempts (
    delivery_id TEXT NOT NULL REFERENCES webhook_deliveries (id) ON DELETE CASCADE,
    attempt INTEGER NOT NULL,
    started_at TEXT NOT NULL,
    duration_ms INTEGER NOT NULL,
    -- The receiver's status; 0 when there was no answer (refused, timed out, blocked).
    status INTEGER NOT NULL,
    response TEXT,
    error TEXT,
    trigger TEXT NOT NULL,
    PRIMARY KEY (delivery_id, attempt)
);

-- Keys the service itself holds (the event-stream token key), made on first use.
CREATE TABLE service_keys (
    name TEXT PRIMARY KEY NOT NULL,
    secret TEXT NOT NULL,
    created_at TEXT NOT NULL
);
