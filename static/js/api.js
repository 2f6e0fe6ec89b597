// Thin wrapper over the backstep HTTP API (docs/wire.md). A read that cannot reach the
// server waits until it is back (net.js) and tries again; a write reports a NetError.
import { markLost, back } from './net.js';

export class ApiError extends Error {
  constructor(status, body) {
    const error = body?.error;
    super(error ? `${error.code}: ${error.message}` : `HTTP ${status}`);
    this.status = status;
    this.body = body;
    this.details = error?.details || [];
  }
}

/** No answer at all: the server is down or unreachable (not an HTTP error). */
export class NetError extends Error {
  constructor() { super('the server did not answer'); this.net = true; }
}

/**
 * An answer that says the server is away rather than that the request was wrong: a proxy in
 * front of it with no server behind (502, 504), or the server shutting down (503
 * `shutting_down`). A read waits for it as for no answer at all.
 */
const away = (res, data) => res.status === 502 || res.status === 504 || data?.error?.code === 'shutting_down';

async function call(method, path, body) {
  for (;;) {
    let res;
    try {
      res = await fetch(path, body === undefined ? { method } : { method, headers: { 'content-type': 'application/json' }, body: JSON.stringify(body) });
    } catch {
      markLost();
      if (method !== 'GET') throw new NetError();
      await back();
      continue;
    }
    const text = await res.text();
    let data = null;
    try { data = text ? JSON.parse(text) : null; } catch { data = text; }
    if (method === 'GET' && away(res, data)) { markLost(); await back(); continue; }
    // Not signed in: auth.js asks for a token and reloads the page with it. A read waits for
    // that rather than filling the page behind the dialog with "unauthorized".
    if (method === 'GET' && res.status === 401) await new Promise(() => {});
    if (!res.ok) throw new ApiError(res.status, data);
    return data;
  }
}

const job = (id) => `/api/jobs/${encodeURIComponent(id)}`;
/** The trajectory route; `q` picks an ensemble member: "member=3&variant=base". */
const traj = (id, q) => `${job(id)}/trajectory${q ? `?${q}` : ''}`;

export const api = {
  constants: () => call('GET', '/api/constants'),
  presets: () => call('GET', '/api/presets'),
  preset: (name) => call('GET', `/api/presets/${encodeURIComponent(name)}`),
  validate: (body) => call('POST', '/api/validate', body),
  submit: (body) => call('POST', '/api/jobs', body).then(remember),
  jobs: (limit) => call('GET', `/api/jobs?limit=${limit}&offset=0`),
  job: (id) => call('GET', job(id)).then(remember),
  cancel: (id) => call('DELETE', job(id)),
  /** Deletes a job and its trajectory (cancelled first if it has not ended). */
  remove: (id) => call('DELETE', `${job(id)}?purge=true`),
  whoami: () => call('GET', '/api/whoami'),
  trajectory: (id, q) => call('GET', traj(id, q)),
  csvUrl: (id, q) => traj(id, q ? `${q}&format=csv` : 'format=csv'),
  /** The websocket of a job: binary sample frames, from sample `from` on (docs/wire.md). */
  streamUrl: (id, from = 0) => `${location.protocol === 'https:' ? 'wss' : 'ws'}://${location.host}${job(id)}/stream?format=binary&from=${from}`,
};

/**
 * The service's constants document (GET /api/constants, docs/wire.md): statuses, metrics,
 * presets, and each spec field's help, default and allowed values. Filled once at start.
 */
export const constants = { statuses: [], metrics: [], ensemble_metrics: [], presets: [], fields: {}, examples: {} };
const byStatus = new Map();

export async function loadConstants() {
  Object.assign(constants, await api.constants());
  for (const s of constants.statuses) byStatus.set(s.name, s);
}

/** A job with this status will not change any more. */
export const isFinal = (status) => !!byStatus.get(status)?.final;
/** A final status of a run that stopped before t_end. */
export const endsEarly = (status) => !!byStatus.get(status)?.ends_early;
/**
 * The kind of each job seen in full ('sweep', 'tune', 'convergence' or 'run'): a listing
 * leaves out specs and study results, so the history asks once for jobs it cannot tell.
 */
export const kinds = new Map();
function remember(j) {
  if (j?.id && j.spec) kinds.set(j.id, j.sweep || j.spec.sweep ? 'sweep' : j.tune || j.spec.tune ? 'tune' : j.spec.convergence ? 'convergence' : 'run');
  return j;
}
/** A listed job whose kind the listing does not tell: member runs or no result, and not seen in full. */
export const kindUnknown = (j) => !kinds.has(j.id) && !j.ensemble && !j.convergence && (j.progress?.runs != null || (isFinal(j.status) && !j.summary));
/** A convergence study (SPEC 6.3): its result, its spec, or in a listing, member runs without an ensemble. */
export const isConv = (job) => !isDesign(job) && (kinds.get(job.id) === 'convergence' || !!(job.convergence || job.spec?.convergence || (!job.ensemble && job.progress?.runs != null && !kinds.has(job.id))));
/** A sweep or a tuning run (SPEC 6.5): its result or its spec says so, or it was seen in full. */
export const isDesign = (job) => !!(job.sweep || job.tune || job.spec?.sweep || job.spec?.tune || ['sweep', 'tune'].includes(kinds.get(job.id)));
/** A spec field's {description, default, values}, by path ("controller.kb[1]" works). */
export const field = (path) => constants.fields[path.replace(/\[\d+\]/g, '')] || {};
/** The defaults under a path prefix, as an object: defaultsUnder('plant') → {mass, ...}. */
export const defaultsUnder = (prefix) => Object.fromEntries(Object.entries(constants.fields)
  .filter(([p, f]) => 'default' in f && p.startsWith(`${prefix}.`) && !p.slice(prefix.length + 1).includes('.'))
  .map(([p, f]) => [p.slice(prefix.length + 1), f.default]));
