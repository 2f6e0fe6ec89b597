-- What kind of job each one is, so that listings can tell without loading the spec:
-- {"runs": N, "variants": ["base", NAME, ...]} for an ensemble or a comparison (a spec with
-- `ensemble`, or with a non-empty `compare` alone: one member), NULL for a single run.
ALTER TABLE jobs ADD COLUMN ensemble TEXT;

UPDATE jobs SET ensemble = json_object(
    'runs', coalesce(json_extract(spec, '$.ensemble.runs'), 1),
    -- json(): a subquery's result is plain text, not JSON, to json_object.
    'variants', json((
        SELECT json_group_array(name ORDER BY position) FROM (
            SELECT 'base' AS name, -1 AS position
            UNION ALL
            SELECT json_extract(value, '$.name'), key FROM json_each(spec, '$.compare')
        )
    ))
)
WHERE json_type(spec, '$.ensemble') = 'object'
   OR coalesce(json_array_length(spec, '$.compare'), 0) > 0;
