-- What kind of job each one is (see ../20261214000000_job_ensemble.sql). A PostgreSQL
-- database starts at this version's release with every migration, so it has no older rows
-- to fill in.
ALTER TABLE jobs ADD COLUMN ensemble TEXT;
