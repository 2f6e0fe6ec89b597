// The websocket protocol of a job (docs/wire.md): hello, sample batches in order with no gap
// and no repeat (binary frames of f64 columns), ensemble progress, final. When the socket
// closes early the page reconnects with a growing delay and resumes from the last sample it
// has (`?from=`), also after the server was restarted and ran the job again.
import { api } from './api.js';
import { S } from './state.js';
import { markLost, backoff } from './net.js';

export function closeStream() {
  clearTimeout(S.retryTimer);
  if (S.ws) { S.ws.onclose = null; S.ws.onmessage = null; S.ws.onerror = null; try { S.ws.close(); } catch { /* closed */ } S.ws = null; }
}

/** Append a samples frame ({start, columns}) to run.cols; samples before run.samples are not repeated. */
export function appendSamples(run, msg) {
  const start = msg.start ?? run.samples;
  const c = msg.columns || {};
  const skip = Math.max(0, run.samples - start);
  if (start > run.samples) console.warn(`stream gap: expected ${run.samples}, got ${start}`);
  for (const [name, arr] of Object.entries(c)) {
    const dst = (run.cols[name] ||= []);
    for (let i = skip; i < arr.length; i++) dst.push(arr[i]);
  }
  run.samples += Math.max(0, (c.t || []).length - skip);
}

/**
 * A binary samples frame (docs/wire.md: 'BSS1', u32 start, count, columns, then f64
 * columns) appended to run.cols straight from the frame's buffer, with no array in between;
 * samples before run.samples are not repeated. Non-finite values become gaps (null), as in
 * the JSON frames; the columns stay arrays of plain doubles otherwise.
 */
export function appendBinary(run, buf) {
  const head = new DataView(buf, 0, 16);
  const start = head.getUint32(4, true);
  const count = head.getUint32(8, true);
  const width = head.getUint32(12, true);
  const values = new Float64Array(buf, 16, count * width);
  const skip = Math.max(0, run.samples - start);
  if (start > run.samples) console.warn(`stream gap: expected ${run.samples}, got ${start}`);
  (run.names || []).slice(0, width).forEach((name, c) => {
    const dst = (run.cols[name] ||= []);
    for (let k = skip, at = c * count + skip; k < count; k++, at++) { const v = values[at]; dst.push(v - v === 0 ? v : null); }
  });
  run.samples += Math.max(0, count - skip);
}

/**
 * Follow run's stream into the run object. on.reset(): the columns start anew (hello);
 * on.data(): samples or progress arrived; on.stats(): running statistics; on.final(): the job
 * ended; on.text(msg): a line for the user (null: clear the last one).
 */
export function follow(run, on, attempt = 0) {
  run.via = 'stream';
  const resume = run.samples > 0 && !run.ens && !run.conv && !run.design;
  const ws = new WebSocket(api.streamUrl(run.id, resume ? run.samples : 0));
  ws.binaryType = 'arraybuffer';
  S.ws = ws;
  let answered = false;
  ws.onmessage = (ev) => {
    if (S.run !== run) return;
    if (!answered) { answered = true; attempt = 0; on.text(null); }
    if (typeof ev.data !== 'string') {
      appendBinary(run, ev.data);
      if (run.status === 'queued') run.status = 'running';
      on.data();
      return;
    }
    let msg;
    try { msg = JSON.parse(ev.data); } catch { return; }
    if (msg.type === 'hello') {
      const j = msg.job;
      if (j) { run.job = { ...run.job, ...j }; run.status = j.status; run.spec = j.spec || run.spec; run.stats = j.statistics || run.stats; }
      if (run.ens || run.conv || run.design) return;
      const names = msg.names || run.names;
      // Resuming keeps what arrived before; the samples go on from run.samples.
      if (resume && String(names) === String(run.names)) { on.data(); return; }
      run.names = names;
      run.cols = Object.fromEntries(run.names.map((name) => [name, []]));
      run.samples = 0;
      on.reset();
    } else if (msg.type === 'samples') appendSamples(run, msg);
    else if (msg.type === 'ensemble_progress') {
      run.ensemble = { done: msg.done, runs: msg.runs };
      run.stats = msg.statistics || run.stats;
      on.stats();
    }
    if (msg.type === 'samples' || msg.type === 'ensemble_progress') {
      if (run.status === 'queued') run.status = 'running';
      on.data();
    } else if (msg.type === 'final') {
      Object.assign(run, { final: true, finalAt: performance.now(), status: msg.status, summary: msg.summary || run.summary, error: msg.error || null, stats: msg.statistics || run.stats, convergence: msg.convergence || run.convergence });
      on.final();
    }
  };
  ws.onclose = (ev) => {
    if (S.ws === ws) S.ws = null;
    if (run.final || S.run !== run) return;
    // The socket went away before the final frame: try again, later each time, and resume.
    if (!answered || ev.code !== 1000) markLost();
    const wait = backoff(attempt);
    on.text(`Lost the stream at sample ${run.samples}; reconnecting in ${(wait / 1000).toFixed(1)} s (attempt ${attempt + 1})…`);
    clearTimeout(S.retryTimer);
    S.retryTimer = setTimeout(() => { if (S.run === run && !run.final) follow(run, on, attempt + 1); }, wait);
  };
}
