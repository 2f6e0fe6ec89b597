-- Workspaces of a teaching lab (SPEC 6.6): their members' tokens (stored as SHA-256 hashes,
-- never in the clear) and the owner of every job. Jobs submitted without --auth have no
-- owner (NULL), as have all the jobs stored before this migration.
CREATE TABLE workspaces (
    id         TEXT PRIMARY KEY,
    name       TEXT NOT NULL UNIQUE,
    created_at INTEGER NOT NULL,
    -- Milliseconds since the Unix epoch after which the tokens no longer work; NULL: never.
    expires_at INTEGER,
    -- The quota of SPEC 6.6 as JSON: {"max_running", "max_queued", "max_steps_per_job",
    -- "max_samples_per_job"}, each null for no limit.
    quota      TEXT NOT NULL
);

CREATE TABLE tokens (
    hash         TEXT PRIMARY KEY,
    workspace_id TEXT NOT NULL REFERENCES workspaces (id) ON DELETE CASCADE,
    -- `instructor` or `student`.
    role         TEXT NOT NULL,
    -- The member's name in the workspace: `instructor`, `student-01`, ...
    member       TEXT NOT NULL
);

ALTER TABLE jobs ADD COLUMN workspace TEXT;
ALTER TABLE jobs ADD COLUMN owner TEXT;
CREATE INDEX jobs_by_owner ON jobs (workspace, owner);
