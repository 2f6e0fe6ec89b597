-- The lab exercises a workspace offers (SPEC 6.6), as a JSON array of their names; NULL:
-- every exercise of the server's --presets folder (as for the workspaces made before).
ALTER TABLE workspaces ADD COLUMN exercises TEXT;
