-- Workspaces of a teaching lab (SPEC 6.6), as ../20261218000000_workspaces.sql for SQLite.
CREATE TABLE workspaces (
    id         TEXT PRIMARY KEY,
    name       TEXT NOT NULL UNIQUE,
    created_at BIGINT NOT NULL,
    -- Milliseconds since the Unix epoch after which the tokens no longer work; NULL: never.
    expires_at BIGINT,
    -- The quota of SPEC 6.6 as JSON.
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
