-- The calibrations of a site and train type (POST /v1/estimates by site_id picks among them,
-- docs/service.md "Picking the site's calibration"): the site and train type of each job, read from
-- its normalized request (virtual columns, so rows stored before this migration have them too),
-- and an index to find a site's succeeded calibrations of a train type, newest first.
ALTER TABLE jobs ADD COLUMN site_id TEXT GENERATED ALWAYS AS (json_extract(request, '$.site_id')) VIRTUAL;
ALTER TABLE jobs ADD COLUMN vehicle TEXT GENERATED ALWAYS AS (json_extract(request, '$.vehicle')) VIRTUAL;
CREATE INDEX jobs_by_site_vehicle ON jobs (site_id, vehicle, status, seq);
