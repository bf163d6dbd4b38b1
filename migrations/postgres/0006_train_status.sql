-- What a train asks of its asset manager, kept beside its body so that `GET /v1/trains?status=`
-- and `GET /v1/trains/export.csv` (docs/service.md "Trains for people") filter without reading
-- every stored body: a bit mask computed by the database from the body itself (nested CASE, so
-- that a length is asked only of an array). 1: a vehicle
-- `over` the line category (`overloads.over` not empty); 2: a vehicle badly loaded side to side
-- (`imbalances.over` not empty); 4: a wheel flat listed (`flats` not empty). Adding the stored
-- column computes it for the rows already there.
ALTER TABLE trains ADD COLUMN status_flags INTEGER GENERATED ALWAYS AS (
    CASE WHEN jsonb_typeof((body::jsonb) -> 'overloads' -> 'over') = 'array'
         THEN CASE WHEN jsonb_array_length((body::jsonb) -> 'overloads' -> 'over') > 0 THEN 1 ELSE 0 END ELSE 0 END
  + CASE WHEN jsonb_typeof((body::jsonb) -> 'imbalances' -> 'over') = 'array'
         THEN CASE WHEN jsonb_array_length((body::jsonb) -> 'imbalances' -> 'over') > 0 THEN 2 ELSE 0 END ELSE 0 END
  + CASE WHEN jsonb_typeof((body::jsonb) -> 'flats') = 'array'
         THEN CASE WHEN jsonb_array_length((body::jsonb) -> 'flats') > 0 THEN 4 ELSE 0 END ELSE 0 END
) STORED;
