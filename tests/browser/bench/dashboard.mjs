// Timings of the dashboard in headless Chromium, printed, not asserted (wall-clock figures
// depend on the machine and its load, so they are no test):
//
//   node tests/browser/bench/dashboard.mjs            # starts target/debug/backstep itself
//   BACKSTEP_BIN=target/release/backstep node tests/browser/bench/dashboard.mjs
//   BACKSTEP_URL=http://127.0.0.1:8080 node tests/browser/bench/dashboard.mjs
//
// 1. One full redraw of the five plots of a finished 5001-sample example1 run (mean of 20),
//    and the redraws per second that allows.
// 2. Typing into a form field while a long run streams: the time page.fill takes, per
//    keystroke batch, over 10 edits.
// 3. A 200,001-sample run (t_end = 200 s, sample_dt = 1 ms) started from the form and
//    watched to its end: the time from Run to the last sample on screen, the long tasks
//    (PerformanceObserver 'longtask', over 50 ms) while it streams, typing while it
//    streams, the bytes that came over the websocket, and a redraw of the finished run.
import { startServer, launchBrowser, newPage, openDashboard, waitFinal, finishedJob, getJSON, SLOW_RUN } from '../helpers.mjs';
import os from 'node:os';

const server = await startServer();
const browser = await launchBrowser();
const stats = (xs) => {
  const s = [...xs].sort((a, b) => a - b);
  return `median ${s[Math.floor(s.length / 2)].toFixed(1)} ms, max ${s.at(-1).toFixed(1)} ms (n = ${s.length})`;
};
try {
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

  const big = await newPage(browser, { width: 1440, height: 900 });
  await big.addInitScript(() => {
    window.__longtasks = [];
    new PerformanceObserver((list) => { for (const e of list.getEntries()) window.__longtasks.push({ at: e.startTime, ms: e.duration }); }).observe({ type: 'longtask', buffered: true });
  });
  let bytes = 0;
  big.on('websocket', (ws) => ws.on('framereceived', (f) => { bytes += typeof f.payload === 'string' ? f.payload.length : f.payload.byteLength; }));
  await openDashboard(big, server.url);
  await big.waitForFunction(() => window.__backstep.state.presetName === 'example1');
  await big.fill('[data-path="sim.t_end"]', '200');
  await big.fill('[data-path="sim.sample_dt"]', '0.001');
  await big.waitForFunction(() => window.__backstep.state.spec.sim.sample_dt === 0.001 && window.__backstep.state.spec.sim.t_end === 200);
  const t0 = await big.evaluate(() => { window.__longtasks.length = 0; return performance.now(); });
  await big.click('#run');
  const keys = [];
  await big.waitForFunction(() => { const r = window.__backstep.state.run; return r && r.samples > 0; }, null, { timeout: 60_000 });
  for (let i = 0; i < 10 && !(await big.evaluate(() => window.__backstep.state.run.final)); i++) {
    const k0 = performance.now();
    await big.fill('[data-path="noise.seed"]', String(200 + i));
    keys.push(performance.now() - k0);
  }
  await waitFinal(big, 300_000);
  const res = await big.evaluate((start) => {
    const run = window.__backstep.state.run;
    const during = window.__longtasks.filter((x) => x.at >= start && x.at < run.finalAt).map((x) => x.ms);
    const after = window.__longtasks.filter((x) => x.at >= run.finalAt).map((x) => x.ms);
    return { ms: run.finalAt - start, samples: run.samples, wall: run.summary.wall_ms, tasks: during, after };
  }, t0);
  const redraw = await big.evaluate(() => window.__backstep.bench(10));
  console.log(`200,001-sample run: simulated in ${res.wall.toFixed(0)} ms; on screen after ${(res.ms / 1000).toFixed(1)} s (Run to final frame); ${(bytes / 1e6).toFixed(1)} MB over the websocket`);
  const list = (xs) => `${xs.length}${xs.length ? ` (${xs.map((x) => x.toFixed(0)).join(', ')} ms)` : ''}`;
  console.log(`  long tasks (> 50 ms) while streaming: ${list(res.tasks)}; after the final frame: ${list(res.after)}`);
  if (keys.length) console.log(`  typing while it streams: ${stats(keys)}`);
  console.log(`  full redraw of the finished run (cut, decimate, draw 9 charts and 2 XY plots): ${redraw.toFixed(1)} ms`);
  console.log(`  machine: ${os.cpus().length} × ${os.cpus()[0]?.model || 'cpu'}, load ${os.loadavg().map((x) => x.toFixed(1)).join(' ')}`);
  await big.context().close();
} finally {
  await browser.close();
  await server.stop();
}
