-- The result of a convergence study (SPEC 6.3) as JSON; NULL for every other job.
ALTER TABLE jobs ADD COLUMN convergence TEXT;
