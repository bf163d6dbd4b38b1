-- What a train asks of its asset manager, kept beside its body so that `GET /v1/trains?status=`
-- and `GET /v1/trains/export.csv` (docs/service.md "Trains for people") filter without reading
-- every stored body: a bit mask computed by the database from the body itself, so no writer can
-- get it wrong. 1: a vehicle `over` the line category (`overloads.over` not empty); 2: a vehicle
-- badly loaded side to side (`imbalances.over` not empty); 4: a wheel flat listed (`flats` not
-- empty). SQLite adds a STORED generated column only to a new table, so the table is rebuilt
-- (the rows keep their positions, which are the cursors already handed out).
CREATE TABLE trains_new (
    seq         INTEGER PRIMARY KEY AUTOINCREMENT,
    id          TEXT    NOT NULL UNIQUE,
    site_id     TEXT,
    body        TEXT    NOT NULL,           -- the response JSON, verbatim
    created_ms  INTEGER NOT NULL,
    status_flags INTEGER GENERATED ALWAYS AS (
        (COALESCE(json_array_length(body, '$.overloads.over'), 0) > 0)
        + 2 * (COALESCE(json_array_length(body, '$.imbalances.over'), 0) > 0)
        + 4 * (COALESCE(json_array_length(body, '$.flats'), 0) > 0)
    ) STORED
);
INSERT INTO trains_new (seq, id, site_id, body, created_ms)
    SELECT seq, id, site_id, body, created_ms FROM trains;
-- The sequence goes on from the old table's, as AUTOINCREMENT promises.
DELETE FROM sqlite_sequence WHERE name = 'trains_new';
INSERT INTO sqlite_sequence (name, seq) SELECT 'trains_new', seq FROM sqlite_sequence WHERE name = 'trains';
DROP TABLE trains;
ALTER TABLE trains_new RENAME TO trains;
CREATE INDEX trains_by_site ON trains (site_id, seq);
