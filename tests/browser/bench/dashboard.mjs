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
import { startServer, launchBrowser, newPage, openDashboard, waitFinal, finishedJob, getJSON, SLOW_RUN } from '../helpers.mjs';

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
} finally {
  await browser.close();
  await server.stop();
}
