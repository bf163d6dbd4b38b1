-- Reference vehicles and drift (docs/service.md "Reference vehicles and drift", docs/model.md §13).
-- A reference is a vehicle of known axle loads that runs over a site again and again; each
-- identified passage of one is a row of `drift_passages`, written in the same transaction as the
-- train it was weighed in and kept when that train is deleted (the monitor's history is its own).
-- Deleting a reference deletes its passages with it.
CREATE TABLE reference_vehicles (
    seq         BIGINT  GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    id          TEXT    NOT NULL UNIQUE,
    site_id     TEXT    NOT NULL,
    vehicle     TEXT    NOT NULL,           -- the vehicle type's name, as trains name it
    tag         TEXT,                       -- the tag a reader gives it; NULL: every vehicle of its type
    body        TEXT    NOT NULL,           -- the response JSON, verbatim
    created_ms  BIGINT  NOT NULL
);
CREATE INDEX reference_vehicles_by_site ON reference_vehicles (site_id, seq);
CREATE TABLE drift_passages (
    seq             BIGINT  GENERATED ALWAYS AS IDENTITY PRIMARY KEY,
    site_id         TEXT    NOT NULL,
    reference_id    TEXT    NOT NULL,       -- no foreign key: deleting a reference deletes these in its transaction
    train_id        TEXT    NOT NULL,       -- no foreign key: the passage outlives its train
    position        BIGINT  NOT NULL,       -- the vehicle's place in the train
    at_ms           BIGINT  NOT NULL,       -- the train's recorded_at, else its stored time
    estimate_n      DOUBLE PRECISION NOT NULL,       -- the vehicle total
    known_n         DOUBLE PRECISION NOT NULL,
    uncertainty_rel DOUBLE PRECISION NOT NULL,       -- the reference's, when the passage was weighed
    residual_rel    DOUBLE PRECISION NOT NULL,
    z               DOUBLE PRECISION NOT NULL,
    created_ms      BIGINT  NOT NULL
);
CREATE INDEX drift_passages_by_site ON drift_passages (site_id, at_ms, seq);
CREATE INDEX drift_passages_by_reference ON drift_passages (reference_id);
