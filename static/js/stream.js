// The websocket protocol of a job (docs/wire.md): hello, sample batches in order with no gap
// and no repeat (binary frames of f64 columns), ensemble progress, final. When the socket
// closes early the page reconnects with a growing delay and resumes from the last sample it
// has (`?from=`), also after the server was restarted and ran the job again.
import { api, isFinal } from './api.js';
import { state } from './state.js';
import { markLost, backoff } from './net.js';

/** The socket of the run on screen, and the timer of its next reconnection. */
let socket = null;
let retryTimer = 0;

export function closeStream() {
  clearTimeout(retryTimer);
  if (socket) { socket.tick?.port1.close(); socket.onclose = null; socket.onmessage = null; socket.onerror = null; try { socket.close(); } catch { /* closed */ } socket = null; }
}

/** Append a samples frame ({start, columns}) to run.cols; samples before run.samples are not repeated. */
export function appendSamples(run, msg) {
  const start = msg.start ?? run.samples;
  const c = msg.columns || {};
  const skip = Math.max(0, run.samples - start);
  if (start > run.samples) console.warn(`stream gap: expected ${run.samples}, got ${start}`);
  for (const [name, arr] of Object.entries(c)) {
    let dst = (run.cols[name] ||= []);
    if (!Array.isArray(dst)) dst = run.cols[name] = Array.from(dst);
    for (let i = skip; i < arr.length; i++) dst.push(arr[i]);
  }
  run.samples += Math.max(0, (c.t || []).length - skip);
}

/** The samples a run will have, t_end / sample_dt + 1 (SPEC 2.6): its columns' room at once. */
function expected(run) {
  const { t_end: te, sample_dt: st, dt } = run.spec?.sim || {};
  return te > 0 && (st || dt) > 0 ? Math.min(1 << 22, Math.round(te / (st || dt)) + 1) : 0;
}

/**
 * A binary samples frame (docs/wire.md) appended to run.cols, with no repeat. A column is a
 * view of a Float64Array with room for the whole run (run.room), filled in place; one that
 * meets a non-finite value becomes a plain array with gaps (null), as in the JSON frames.
 */
export function appendBinary(run, buf) {
  const head = new DataView(buf, 0, 16);
  const start = head.getUint32(4, true);
  const count = head.getUint32(8, true);
  const width = head.getUint32(12, true);
  const values = new Float64Array(buf, 16, count * width);
  const skip = Math.max(0, run.samples - start);
  if (start > run.samples) console.warn(`stream gap: expected ${run.samples}, got ${start}`);
  const room = (run.room ||= {});
  (run.names || []).slice(0, width).forEach((name, c) => {
    const src = values.subarray(c * count + skip, (c + 1) * count);
    let dst = run.cols[name] || [];
    const have = dst.length;
    let finite = true;
    for (let i = 0; i < src.length && finite; i++) finite = src[i] - src[i] === 0;
    if (finite && (have === 0 || !Array.isArray(dst))) {
      let b = room[name];
      if (!b || b.length < have + src.length) {
        const nb = new Float64Array(Math.max(have + src.length, 2 * (b?.length || 0), expected(run)));
        nb.set(dst);
        b = room[name] = nb;
      }
      b.set(src, have);
      run.cols[name] = b.subarray(0, have + src.length);
      return;
    }
    if (!Array.isArray(dst)) dst = Array.from(dst);
    run.cols[name] = dst;
    for (const v of src) dst.push(v - v === 0 ? v : null);
  });
  run.samples += Math.max(0, count - skip);
}

/**
 * A `tune_progress` frame into the run's tuning result (docs/wire.md): the evaluations
 * numbered `from` on (a new socket sends them all again from 0), the best so far, the budget.
 */
export function mergeTune(run, msg) {
  const spec = run.spec?.tune || {};
  const tune = (run.job.tune ||= { minimize: spec.minimize, budget: msg.budget, evaluations: [], best: null, validation: null });
  const from = Math.min(msg.from ?? tune.evaluations.length, tune.evaluations.length);
  tune.evaluations.splice(from, msg.evaluations?.length || 0, ...(msg.evaluations || []));
  tune.best = msg.best ?? tune.best;
  if (msg.budget != null) tune.budget = msg.budget;
}

/**
 * Follow run's stream into the run object. on.reset(): the columns start anew (hello);
 * on.data(): samples or progress arrived; on.stats(): running statistics; on.tune(): a tuning
 * run's evaluations so far (run.job.tune); on.final(): the job ended; on.text(msg): a line for the user (null: clear the last one).
 */
export function follow(run, on, attempt = 0) {
  run.via = 'stream';
  const resume = run.samples > 0 && !run.ens && !run.conv && !run.design;
  const ws = new WebSocket(api.streamUrl(run.id, resume ? run.samples : 0));
  ws.binaryType = 'arraybuffer';
  socket = ws;
  let answered = false;
  // Chromium hands over all the frames that have arrived in one task: they are queued here
  // and read in tasks of at most ~4 ms, in order (the close after them too), so that a
  // burst of frames never blocks the page.
  const queue = [];
  const tick = new MessageChannel();
  tick.port1.onmessage = () => {
    const t0 = performance.now();
    while (queue.length && socket === ws && performance.now() - t0 < 4) { const x = queue.shift(); if (x.code != null) closed(x); else read(x.data); }
    if (queue.length && socket === ws) tick.port2.postMessage(0);
    else if (socket !== ws) { queue.length = 0; tick.port1.close(); }
  };
  ws.tick = tick;
  const push = (x) => { if (queue.push(x) === 1) tick.port2.postMessage(0); };
  ws.onmessage = push;
  const read = (data) => {
    if (state.run !== run) return;
    if (!answered) { answered = true; attempt = 0; on.text(null); }
    if (typeof data !== 'string') {
      appendBinary(run, data);
      if (run.status === 'queued') run.status = 'running';
      on.data();
      return;
    }
    let msg;
    try { msg = JSON.parse(data); } catch { return; }
    if (msg.type === 'hello') {
      const j = msg.job;
      if (j) { run.job = { ...run.job, ...j }; run.status = j.status; run.spec = j.spec || run.spec; run.stats = j.statistics || run.stats; }
      if (run.ens || run.conv || run.design) return;
      const names = msg.names || run.names;
      // Resuming keeps what arrived before; the samples go on from run.samples.
      if (resume && String(names) === String(run.names)) { on.data(); return; }
      run.names = names;
      run.cols = Object.fromEntries(run.names.map((name) => [name, []]));
      run.room = {};
      run.samples = 0;
      on.reset();
    } else if (msg.type === 'samples') appendSamples(run, msg);
    else if (msg.type === 'tune_progress') {
      mergeTune(run, msg);
      on.tune?.();
    }
    else if (msg.type === 'ensemble_progress') {
      run.ensemble = { done: msg.done, runs: msg.runs };
      run.stats = msg.statistics || run.stats;
      on.stats();
    }
    if (msg.type === 'samples' || msg.type === 'ensemble_progress' || msg.type === 'tune_progress') {
      if (run.status === 'queued') run.status = 'running';
      on.data();
    } else if (msg.type === 'final' && !isFinal(msg.status) && msg.status === 'interrupted') {
      // Interrupted by the server's shutdown: not the end (SPEC 5.4), the job runs again at
      // the next start. The page keeps what it has and follows the re-run once it is back.
      run.status = 'interrupted';
      run.interrupted = { t: run.cols?.t?.at(-1) ?? null };
      on.text(`Interrupted by a server restart at t = ${run.interrupted.t == null ? '?' : run.interrupted.t.toFixed(1)} s; the server runs it again when it is back, and this page follows.`);
      on.data();
    } else if (msg.type === 'final') {
      Object.assign(run, { final: true, finalAt: performance.now(), status: msg.status, summary: msg.summary || run.summary, error: msg.error || null, stats: msg.statistics || run.stats, convergence: msg.convergence || run.convergence, goal: msg.goal || run.goal });
      on.final();
    }
  };
  ws.onclose = push;
  const closed = (ev) => {
    if (socket === ws) socket = null;
    if (run.final || state.run !== run) return;
    // The socket went away before the final frame: try again, later each time, and resume.
    if (!answered || ev.code !== 1000) markLost();
    const wait = backoff(attempt);
    // Interrupted by a shutdown: still so until the server is back and runs it again.
    const at = (t) => (t == null ? '?' : t.toFixed(1));
    const why = run.status === 'interrupted' ? `Interrupted by a server restart at t = ${at(run.interrupted.t)} s; waiting for the server to run it again`
      : ev.code === 1001 ? `The server is shutting down (at t = ${at(run.cols?.t?.at(-1))} s); this page follows the run once it is back` : `Lost the stream at sample ${run.samples}`;
    on.text(`${why}; reconnecting in ${(wait / 1000).toFixed(1)} s (attempt ${attempt + 1})…`);
    clearTimeout(retryTimer);
    retryTimer = setTimeout(() => { if (state.run === run && !run.final) follow(run, on, attempt + 1); }, wait);
  };
}
