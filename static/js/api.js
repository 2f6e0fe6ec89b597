// Thin wrapper over the backstep HTTP API (docs/wire.md).

export class ApiError extends Error {
  constructor(status, body) {
    const e = body && body.error;
    super(e ? `${e.code}: ${e.message}` : `HTTP ${status}`);
    this.status = status;
    this.body = body;
    this.code = e ? e.code : null;
    this.details = (e && e.details) || [];
  }
}

export async function call(method, path, body) {
  const init = { method, headers: {} };
  if (body !== undefined) {
    init.headers['content-type'] = 'application/json';
    init.body = JSON.stringify(body);
  }
  const res = await fetch(path, init);
  const text = await res.text();
  let data = null;
  if (text) {
    try { data = JSON.parse(text); } catch { data = text; }
  }
  if (!res.ok) throw new ApiError(res.status, data);
  return data;
}

export const api = {
  presets: () => call('GET', '/api/presets'),
  preset: (name) => call('GET', `/api/presets/${encodeURIComponent(name)}`),
  validate: (body) => call('POST', '/api/validate', body),
  submit: (body) => call('POST', '/api/jobs', body),
  jobs: (limit = 50, offset = 0) => call('GET', `/api/jobs?limit=${limit}&offset=${offset}`),
  job: (id) => call('GET', `/api/jobs/${encodeURIComponent(id)}`),
  cancel: (id) => call('DELETE', `/api/jobs/${encodeURIComponent(id)}`),
  trajectory: (id) => call('GET', `/api/jobs/${encodeURIComponent(id)}/trajectory`),
  csvUrl: (id) => `/api/jobs/${encodeURIComponent(id)}/trajectory?format=csv`,
  streamUrl: (id) => `${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}/api/jobs/${encodeURIComponent(id)}/stream`,
};

/** The preset list may come as names, objects with a name, or wrapped in {presets: [...]}. */
export function normalizePresets(data) {
  let list = data;
  if (list && !Array.isArray(list)) list = list.presets || list.names || Object.keys(list);
  return (list || []).map((p) => (typeof p === 'string'
    ? { name: p, description: '' }
    : { name: p.name, description: p.description || p.what || p.summary || '' }));
}

/** A preset answer may be the bare spec or {name, spec}. */
export function normalizePreset(data) {
  if (data && data.spec && !data.plant) return data.spec;
  return data;
}

/** Terminal statuses. */
export const FINISHED = new Set(['completed', 'barrier_crossed', 'diverged', 'state_violation', 'cancelled', 'failed', 'interrupted']);
export const EARLY = new Set(['barrier_crossed', 'diverged', 'state_violation', 'cancelled', 'failed', 'interrupted']);
export const REASON = { barrier_crossed: 'barrier crossed', diverged: 'diverged', state_violation: 'state violation', cancelled: 'cancelled', failed: 'failed', interrupted: 'interrupted' };
