-- Events and webhooks (docs/service.md "Events and webhooks"). `events` is the outbox: a row is
-- written in the same transaction as what caused it (a train stored, a job failed), with one
-- `webhook_deliveries` row per webhook subscribed to it at that moment, so that no event is lost
-- and none invented. A delivery's state lives here (what is due, who holds it, what each try
-- answered), so that deliveries survive a crash and a restart. Events and deliveries are kept 30
-- days (retention); deleting a webhook deletes its deliveries.
CREATE TABLE events (
    seq         INTEGER PRIMARY KEY AUTOINCREMENT,
    id          TEXT    NOT NULL UNIQUE,
    type        TEXT    NOT NULL,
    site_id     TEXT,
    data        TEXT    NOT NULL,           -- JSON
    created_ms  INTEGER NOT NULL
);
CREATE INDEX events_by_time ON events (created_ms);
CREATE TABLE webhooks (
    seq         INTEGER PRIMARY KEY AUTOINCREMENT,
    id          TEXT    NOT NULL UNIQUE,
    url         TEXT    NOT NULL,
    events      TEXT    NOT NULL,           -- the subscribed types, JSON array
    event_mask  INTEGER NOT NULL,           -- the same as bits (store::events::EventType::bit)
    secret      TEXT    NOT NULL,           -- the HMAC key: signs, never returned
    site_id     TEXT,
    created_ms  INTEGER NOT NULL
);
CREATE TABLE webhook_deliveries (
    seq              INTEGER PRIMARY KEY AUTOINCREMENT,
    webhook_id       TEXT    NOT NULL REFERENCES webhooks (id) ON DELETE CASCADE,
    event_id         TEXT    NOT NULL REFERENCES events (id) ON DELETE CASCADE,
    state            TEXT    NOT NULL DEFAULT 'pending' CHECK (state IN ('pending', 'delivered', 'failed')),
    tries            INTEGER NOT NULL DEFAULT 0,    -- claims so far (a try cut short by a crash counts)
    next_ms          INTEGER,                       -- when the next try is due (pending only)
    lease_owner      TEXT,
    lease_expires_ms INTEGER,
    log              TEXT    NOT NULL DEFAULT '[]', -- the tries' outcomes, JSON array
    created_ms       INTEGER NOT NULL,
    UNIQUE (webhook_id, event_id)
);
CREATE INDEX webhook_deliveries_due ON webhook_deliveries (state, next_ms);
CREATE INDEX webhook_deliveries_by_event ON webhook_deliveries (event_id);
