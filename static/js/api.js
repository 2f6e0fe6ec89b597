// Thin wrapper over the backstep HTTP API (docs/wire.md).

export class ApiError extends Error {
  constructor(status, body) {
    const e = body?.error;
    super(e ? `${e.code}: ${e.message}` : `HTTP ${status}`);
    this.status = status;
    this.body = body;
    this.details = e?.details || [];
  }
}

async function call(method, path, body) {
  const res = await fetch(path, body === undefined ? { method } : { method, headers: { 'content-type': 'application/json' }, body: JSON.stringify(body) });
  const text = await res.text();
  let data = null;
  try { data = text ? JSON.parse(text) : null; } catch { data = text; }
  if (!res.ok) throw new ApiError(res.status, data);
  return data;
}

const job = (id) => `/api/jobs/${encodeURIComponent(id)}`;
/** The trajectory route; `q` picks an ensemble member: "member=3&variant=base". */
const traj = (id, q) => `${job(id)}/trajectory${q ? `?${q}` : ''}`;

export const api = {
  presets: () => call('GET', '/api/presets'),
  preset: (name) => call('GET', `/api/presets/${encodeURIComponent(name)}`),
  validate: (body) => call('POST', '/api/validate', body),
  submit: (body) => call('POST', '/api/jobs', body),
  jobs: (limit) => call('GET', `/api/jobs?limit=${limit}&offset=0`),
  job: (id) => call('GET', job(id)),
  cancel: (id) => call('DELETE', job(id)),
  trajectory: (id, q) => call('GET', traj(id, q)),
  csvUrl: (id, q) => traj(id, q ? `${q}&format=csv` : 'format=csv'),
  streamUrl: (id) => `${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}${job(id)}/stream`,
};

/** Terminal statuses; all but the first end a run early. */
export const FINISHED = new Set(['completed', 'barrier_crossed', 'diverged', 'state_violation', 'cancelled', 'failed', 'interrupted']);
export const EARLY = new Set([...FINISHED].slice(1));
