// Timings of the dashboard in headless Chromium, printed, not asserted (wall-clock figures
// depend on the machine and its load, so they are no test):
//
//   node tests/browser/bench/dashboard.mjs            # starts target/debug/backstep itself
//   BACKSTEP_BIN=target/release/backstep node tests/browser/bench/dashboard.mjs
//   BACKSTEP_URL=http://127.0.0.1:8080 node tests/browser/bench/dashboard.mjs
//   BACKSTEP_BENCH_RUNS=5 BACKSTEP_BENCH_ONLY=large node tests/browser/bench/dashboard.mjs
//
// BACKSTEP_BENCH_RUNS: how many times part 3 runs (each in a fresh page); BACKSTEP_BENCH_ONLY=large:
// part 3 alone; BACKSTEP_BENCH_HOG=N: N threads of this process spin while part 3 runs, so that
// the page is measured on a loaded machine (one spinning thread takes one of the two cores
// of the machines CI runs on).
//
// 1. One full redraw of the five plots of a finished 5001-sample example1 run (mean of 20),
//    and the redraws per second that allows.
// 2. Typing into a form field while a long run streams: the time page.fill takes, per
//    keystroke batch, over 10 edits.
// 3. A 200,001-sample run (t_end = 200 s, sample_dt = 1 ms) started from the form of a fresh
//    page once it has settled (its idle charts made) and watched to its end, then the same
//    again with another seed in that page: the stream's wall time (Run to the final frame); the long tasks
//    (PerformanceObserver 'longtask', over 50 ms) while it streams and in the second after
//    its final frame, each with what its long animation frame ('long-animation-frame')
//    spent in scripts and in rendering; the input latency of keys typed into a form field
//    while it streams (keydown to the next frame after it, measured in the page); the bytes
//    that came over the websocket (counted in the page, so that no frame is copied out of the
//    browser); whether the target, no task over 50 ms while streaming, is met; and a
//    redraw of the finished run.
import { startServer, launchBrowser, newPage, openDashboard, waitFinal, finishedJob, getJSON, SLOW_RUN } from '../helpers.mjs';
import os from 'node:os';
import fs from 'node:fs';
import { Worker } from 'node:worker_threads';

const runs = Math.max(1, Number(process.env.BACKSTEP_BENCH_RUNS || 1));
const only = process.env.BACKSTEP_BENCH_ONLY;
const server = await startServer();
const browser = await launchBrowser();
const stats = (xs) => {
  const s = [...xs].sort((a, b) => a - b);
  return `median ${s[Math.floor(s.length / 2)].toFixed(1)} ms, max ${s.at(-1).toFixed(1)} ms (n = ${s.length})`;
};
const list = (xs) => `${xs.length}${xs.length ? ` (${xs.map((x) => x.ms.toFixed(0)).join(', ')} ms)` : ''}`;
const load = () => os.loadavg().map((x) => x.toFixed(1)).join(' ');
/** The machine's CPU time so far (/proc/stat, in ticks): all of it and what the host stole (a VM's other tenants). */
const cpuTicks = () => {
  try {
    const f = fs.readFileSync('/proc/stat', 'utf8').split('\n')[0].trim().split(/\s+/).slice(1, 9).map(Number);
    return { all: f.reduce((a, b) => a + b, 0), steal: f[7] || 0 };
  } catch { return null; }
};
const stolen = (a, b) => (a && b && b.all > a.all ? `, ${((100 * (b.steal - a.steal)) / (b.all - a.all)).toFixed(0)} % of the CPU stolen by the host` : '');
const hogs = Math.max(0, Number(process.env.BACKSTEP_BENCH_HOG || 0));
/** N threads that spin until they are terminated. */
const spin = (n) => Array.from({ length: n }, () => new Worker('for (;;) {}', { eval: true }));

async function smallRuns() {
  const job = await finishedJob(server.url, { preset: 'example1' });
  const page = await newPage(browser);
  await openDashboard(page, `${server.url}/#/jobs/${job.id}`);
  await waitFinal(page);
  const ms = await page.evaluate(() => window.__backstep.bench(20));
  console.log(`full redraw of a ${job.summary.samples}-sample run: ${ms.toFixed(1)} ms (${Math.round(1000 / ms)} redraws/s)`);
  await page.context().close();

  const live = await newPage(browser);
  await openDashboard(live, server.url);
  await live.waitForFunction(() => window.__backstep.state.presetName === 'example1');
  await live.fill('[data-path="sim.t_end"]', String(SLOW_RUN.sim.t_end));
  await live.fill('[data-path="sim.dt"]', String(SLOW_RUN.sim.dt));
  await live.fill('[data-path="sim.control_dt"]', String(SLOW_RUN.sim.control_dt));
  await live.click('#run');
  await live.waitForFunction(() => { const r = window.__backstep.state.run; return r && r.samples > 0; }, null, { timeout: 60_000 });
  const typing = [];
  for (let i = 0; i < 10; i++) {
    const t0 = performance.now();
    await live.fill('[data-path="noise.seed"]', String(100 + i));
    typing.push(performance.now() - t0);
  }
  const streaming = await live.evaluate(() => !window.__backstep.state.run.final);
  console.log(`typing into a field while a run streams${streaming ? '' : ' (the run had ended)'}: ${stats(typing)}`);
  const id = await live.evaluate(() => window.__backstep.state.run.id);
  await getJSON(`${server.url}/api/jobs/${id}`, { method: 'DELETE' });
  await live.context().close();
}

/** Part 3, once: answers the figures it printed. */
async function largeRun(k) {
  const big = await newPage(browser, { width: 1440, height: 900 });
  await big.addInitScript(() => {
    const B = (window.__bench = { tasks: [], frames: [], keys: [], bytes: 0 });
    new PerformanceObserver((l) => { for (const e of l.getEntries()) B.tasks.push({ at: e.startTime, ms: e.duration }); }).observe({ type: 'longtask', buffered: true });
    new PerformanceObserver((l) => {
      for (const e of l.getEntries()) {
        B.frames.push({
          at: e.startTime, end: e.startTime + e.duration, render: e.renderStart ? e.startTime + e.duration - e.renderStart : 0,
          layout: e.styleAndLayoutStart ? e.startTime + e.duration - e.styleAndLayoutStart : 0,
          scripts: e.scripts.map((x) => `${x.invoker}${x.sourceFunctionName ? ` ${x.sourceFunctionName}` : ''} ${(x.sourceURL || '').split('/').pop()}@${x.sourceCharPosition} ${x.duration.toFixed(0)} ms`),
        });
      }
    }).observe({ type: 'long-animation-frame', buffered: true });
    // A key's latency: from its keydown to the next frame after it has been handled.
    document.addEventListener('keydown', (ev) => { const t = ev.timeStamp; requestAnimationFrame(() => setTimeout(() => B.keys.push({ at: t, ms: performance.now() - t }), 0)); }, true);
    const W = window.WebSocket;
    window.WebSocket = class extends W {
      constructor(...args) { super(...args); this.addEventListener('message', (ev) => { B.bytes += typeof ev.data === 'string' ? ev.data.length : ev.data.byteLength; }); }
    };
  });
  await openDashboard(big, server.url);
  await big.waitForFunction(() => window.__backstep.state.presetName === 'example1');
  await big.fill('[data-path="sim.t_end"]', '200');
  await big.fill('[data-path="sim.sample_dt"]', '0.001');
  await big.waitForFunction(() => window.__backstep.state.spec.sim.sample_dt === 0.001 && window.__backstep.state.spec.sim.t_end === 200);
  // As a user would, Run once the page has settled: the idle page's charts are made.
  await big.waitForFunction(() => window.__backstep.board.allCharts().length > 0 && !window.__backstep.board.busy(), null, { timeout: 5000 }).catch(() => {});
  const first = await measure(big, `200,001-sample run${runs > 1 ? ` #${k + 1}` : ''}, a fresh page`);
  // The same run again with another seed: the page takes the charts it has (no chart made).
  await big.fill('[data-path="noise.seed"]', String(1000 + k));
  await big.waitForFunction((v) => window.__backstep.state.spec.noise.seed === v, 1000 + k);
  const again = await measure(big, '  the same again with another seed, its charts taken again');
  await big.context().close();
  return { first, again };
}

/** One large run started from the form of `big`, watched to its end: its figures, printed. */
async function measure(big, title) {
  await big.focus('[data-path="noise.seed"]');
  const ticks = cpuTicks();
  const t0 = await big.evaluate(() => { const B = window.__bench; B.tasks.length = B.frames.length = B.keys.length = 0; B.bytes = 0; return performance.now(); });
  const before = await big.evaluate(() => window.__backstep.state.run?.id ?? null);
  await big.click('#run');
  await big.waitForFunction((id) => (window.__backstep.state.run?.id ?? null) !== id, before);
  // Type while it streams: a digit and Backspace, over and over, until the final frame.
  await big.focus('[data-path="noise.seed"]');
  for (let i = 0; i < 400 && !(await big.evaluate(() => !!window.__backstep.state.run?.final)); i++) await big.keyboard.press(i % 2 ? 'Backspace' : '7');
  await waitFinal(big, 300_000);
  const steal = stolen(ticks, cpuTicks());
  await big.waitForTimeout(1000);
  const res = await big.evaluate((start) => {
    const B = window.__bench;
    const run = window.__backstep.state.run;
    const frame = (x) => B.frames.find((f) => f.at < x.at + x.ms && f.end > x.at);
    const tasks = B.tasks.map((x) => ({ ...x, frame: frame(x) }));
    return {
      ms: run.finalAt - start, samples: run.samples, bytes: B.bytes,
      during: tasks.filter((x) => x.at >= start && x.at < run.finalAt), after: tasks.filter((x) => x.at >= run.finalAt),
      keys: B.keys.filter((x) => x.at >= start && x.at < run.finalAt).map((x) => x.ms),
    };
  }, t0);
  const redraw = await big.evaluate(() => window.__backstep.bench(10));
  const met = res.during.length === 0;
  console.log(`${title}: on screen ${(res.ms / 1000).toFixed(2)} s after Run (Run to final frame), ${(res.bytes / 1e6).toFixed(1)} MB over the websocket; load ${load()}${steal}`);
  console.log(`  long tasks (> 50 ms) while streaming: ${list(res.during)}; in the second after the final frame: ${list(res.after)}`);
  for (const x of [...res.during, ...res.after]) {
    const f = x.frame;
    console.log(`    ${x.ms.toFixed(0)} ms at ${(x.at - t0).toFixed(0)} ms${f ? `: rendering ${f.render.toFixed(0)} ms (style and layout ${f.layout.toFixed(0)} ms); ${f.scripts.join('; ') || 'no script'}` : ''}`);
  }
  console.log(`  input latency while it streams (keydown to the next frame): ${res.keys.length ? stats(res.keys) : 'no key typed before the end'}`);
  console.log(`  target, no task over 50 ms while streaming: ${met ? 'met' : 'NOT met'}`);
  console.log(`  full redraw of the finished run (cut, decimate, draw 9 charts and 2 XY plots): ${redraw.toFixed(1)} ms`);
  return { ...res, met };
}

try {
  if (only !== 'large') await smallRuns();
  const results = [];
  const spinning = spin(hogs);
  if (hogs) console.log(`${hogs} spinning thread${hogs > 1 ? 's' : ''} beside the page while part 3 runs`);
  try {
    for (let k = 0; k < runs; k++) results.push(await largeRun(k));
  } finally {
    await Promise.all(spinning.map((w) => w.terminate()));
  }
  if (runs > 1) {
    for (const [which, label] of [['first', 'fresh pages'], ['again', 'the same pages again']]) {
      const rs = results.map((r) => r[which]);
      const met = rs.filter((r) => r.met).length;
      const keys = rs.flatMap((r) => r.keys);
      console.log(`${runs} runs in ${label}${hogs ? ` beside ${hogs} spinning thread${hogs > 1 ? 's' : ''}` : ''}: target met in ${met} of ${runs}; long tasks while streaming ${rs.map((r) => r.during.length).join(', ')}, after ${rs.map((r) => r.after.length).join(', ')}; on screen after ${rs.map((r) => (r.ms / 1000).toFixed(2)).join(', ')} s; input latency ${keys.length ? stats(keys) : '—'}`);
    }
  }
  console.log(`machine: ${os.cpus().length} × ${os.cpus()[0]?.model || 'cpu'}, load ${load()}`);
} finally {
  await browser.close();
  await server.stop();
}
