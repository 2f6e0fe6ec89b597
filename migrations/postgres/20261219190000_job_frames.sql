-- Streams and cancellations across replicas (SPEC 6.7, src/jobs/relay.rs).
--
-- While a job runs and another replica streams it (that one sets the job's `watched_until`,
-- ms since the Unix epoch, 5 s ahead, renewed every second), the job's replica writes the
-- samples computed since its last turn (every 200 ms) as one row here: `samples` samples
-- from `first_sample` on, little-endian f64 column after column as in `trajectories`,
-- under the claim `generation` of the run. A
-- replica that streams the job without running it reads the rows past its cursor. The rows
-- of a run go when it ends (the stored trajectory is authoritative then) or when the job is
-- claimed again (its new run starts over).
CREATE TABLE job_frames (
    job_id       TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    generation   BIGINT NOT NULL,
    first_sample BIGINT NOT NULL,
    samples      BIGINT NOT NULL,
    data         BYTEA NOT NULL,
    PRIMARY KEY (job_id, generation, first_sample)
);
ALTER TABLE job_frames ALTER COLUMN data SET STORAGE EXTERNAL;

-- A running job's progress as JSON (members done and asked for, statistics, a sweep's
-- points so far), written by its replica; `cancel_requested` is 1 once `DELETE` asked a
-- replica that does not hold the job to cancel it: the one that holds it does.
ALTER TABLE jobs ADD COLUMN progress TEXT;
ALTER TABLE jobs ADD COLUMN watched_until BIGINT;
ALTER TABLE jobs ADD COLUMN cancel_requested BIGINT NOT NULL DEFAULT 0;
CREATE INDEX jobs_cancel_requested ON jobs (lease_owner)
    WHERE cancel_requested = 1 AND status IN ('queued', 'running', 'interrupted');

-- Every new frame, progress and change of status is notified on `backstep_job` with the
-- job's id, at commit: the replicas that stream the job read it then.
CREATE FUNCTION backstep_job_changed() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    PERFORM pg_notify('backstep_job', NEW.id);
    RETURN NULL;
END;
$$;
CREATE TRIGGER jobs_changed AFTER UPDATE OF status, progress ON jobs
    FOR EACH ROW WHEN (OLD.status IS DISTINCT FROM NEW.status
        OR OLD.progress IS DISTINCT FROM NEW.progress)
    EXECUTE FUNCTION backstep_job_changed();

CREATE FUNCTION backstep_frame_added() RETURNS trigger LANGUAGE plpgsql AS $$
BEGIN
    PERFORM pg_notify('backstep_job', NEW.job_id);
    RETURN NULL;
END;
$$;
CREATE TRIGGER job_frames_added AFTER INSERT ON job_frames
    FOR EACH ROW EXECUTE FUNCTION backstep_frame_added();
