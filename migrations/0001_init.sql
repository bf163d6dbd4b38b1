-- railwim service store (docs/service.md). Times are Unix milliseconds (INTEGER); ids are opaque
-- text with a kind prefix; `seq` orders rows for cursor paging.

-- User vehicles; presets are built in and never stored.
CREATE TABLE vehicles (
    seq         INTEGER PRIMARY KEY AUTOINCREMENT,
    id          TEXT    NOT NULL UNIQUE,
    name        TEXT    NOT NULL,
    definition  TEXT    NOT NULL,           -- VehicleDef JSON, immutable once stored
    created_ms  INTEGER NOT NULL
);

-- Calibration jobs: the REST resource /v1/calibrations and the work queue in one table.
CREATE TABLE jobs (
    seq              INTEGER PRIMARY KEY AUTOINCREMENT,
    id               TEXT    NOT NULL UNIQUE,
    request_hash     TEXT    NOT NULL,      -- sha256 of the normalized request + resolved vehicle
    request          TEXT    NOT NULL,      -- normalized request JSON (defaults filled in)
    vehicle_def      TEXT    NOT NULL,      -- the train type resolved at submission
    status           TEXT    NOT NULL DEFAULT 'queued'
                     CHECK (status IN ('queued', 'running', 'succeeded', 'failed', 'cancelled')),
    progress_done    INTEGER NOT NULL DEFAULT 0,
    progress_total   INTEGER NOT NULL,
    result           TEXT,                  -- Calibration JSON once succeeded
    error            TEXT,                  -- {"message", "field"?} JSON once failed
    lease_owner      TEXT,                  -- worker process holding a running job
    lease_expires_ms INTEGER,               -- past this, the sweep puts the job back in the queue
    attempts         INTEGER NOT NULL DEFAULT 0,
    created_ms       INTEGER NOT NULL,
    updated_ms       INTEGER NOT NULL,
    started_ms       INTEGER,
    finished_ms      INTEGER
);

-- Idempotency: at most one live (queued, running or succeeded) job per normalized request. A
-- cancelled or failed job does not block a new submission of the same request. Enforced here, not
-- by read-then-write, so concurrent identical submissions cannot both insert.
CREATE UNIQUE INDEX jobs_one_live_per_request
    ON jobs (request_hash) WHERE status IN ('queued', 'running', 'succeeded');
CREATE INDEX jobs_by_status ON jobs (status, seq);

-- Synthetic passages (POST /v1/simulations), stored exactly as returned.
CREATE TABLE simulations (
    seq         INTEGER PRIMARY KEY AUTOINCREMENT,
    id          TEXT    NOT NULL UNIQUE,
    body        TEXT    NOT NULL,           -- the response JSON, verbatim
    readings    TEXT    NOT NULL,           -- the compact passage an estimate needs
    created_ms  INTEGER NOT NULL
);

-- Estimates (POST /v1/estimates), stored exactly as returned.
CREATE TABLE estimates (
    seq             INTEGER PRIMARY KEY AUTOINCREMENT,
    id              TEXT    NOT NULL UNIQUE,
    calibration_id  TEXT    NOT NULL REFERENCES jobs (id),
    body            TEXT    NOT NULL,       -- the response JSON, verbatim
    created_ms      INTEGER NOT NULL
);
