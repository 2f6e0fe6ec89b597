-- The result of a sweep or a tuning run (SPEC 6.5) as JSON, {"sweep": ...} or {"tune": ...};
-- NULL for every other job.
ALTER TABLE jobs ADD COLUMN design TEXT;
