// The websocket protocol of a job (docs/wire.md): hello, sample batches in order with no gap
// and no repeat, ensemble progress, final; and what to do when the socket closes early.
import { api, isFinal } from './api.js';
import { S } from './state.js';

export function closeStream() {
  if (S.ws) { S.ws.onclose = null; S.ws.onmessage = null; S.ws.onerror = null; try { S.ws.close(); } catch { /* closed */ } S.ws = null; }
}

/** Append a samples frame to run.cols; a batch that starts before run.samples is not repeated. */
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
 * Follow run's stream into the run object. on.reset(): the columns start anew (hello);
 * on.data(): samples or progress arrived; on.stats(): running statistics; on.final(): the job
 * ended (also when it ended while the socket was away); on.text(msg): a line for the user.
 */
export function follow(run, on) {
  run.via = 'stream';
  const ws = new WebSocket(api.streamUrl(run.id));
  S.ws = ws;
  ws.onmessage = (ev) => {
    let msg;
    try { msg = JSON.parse(ev.data); } catch { return; }
    if (S.run !== run) return;
    if (msg.type === 'hello') {
      const j = msg.job;
      if (j) { run.job = { ...run.job, ...j }; run.status = j.status; run.spec = j.spec || run.spec; run.stats = j.statistics || run.stats; }
      if (run.ens || run.conv) return;
      run.names = msg.names || run.names;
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
      Object.assign(run, { final: true, status: msg.status, summary: msg.summary || run.summary, error: msg.error || null, stats: msg.statistics || run.stats, convergence: msg.convergence || run.convergence });
      on.final();
    }
  };
  ws.onclose = () => {
    if (S.ws === ws) S.ws = null;
    if (run.final || S.run !== run) return;
    // The socket went away before the final frame: fetch what the server has.
    on.text('Stream closed early; loading the stored result…');
    api.job(run.id).then((job) => {
      Object.assign(run, { job, status: job.status, summary: job.summary, final: isFinal(job.status), convergence: job.convergence || run.convergence });
      if (job.statistics) run.stats = job.statistics;
      if (run.final) on.final(true); else setTimeout(() => { if (S.run === run) follow(run, on); }, 1000);
    }).catch((e) => on.text(`Lost the stream: ${e.message}`));
  };
}
