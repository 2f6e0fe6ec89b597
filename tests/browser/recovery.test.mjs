// A server that dies mid-run and comes back (the real process, killed with SIGKILL and
// started again on the same port and data folder): the page says so, retries with a growing
// delay, resumes the run's stream from the last sample it had, and clears stale errors.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { suite, newPage, screenshot, getJSON, openDashboard, waitFinal } from './helpers.mjs';

const ctx = suite({ own: true, keepData: true });

// 100 s at dt = 1e-5: ten million steps, some seconds of work, so the crash comes mid-run.
const LONG = { t_end: 100, dt: 0.00001, control_dt: 0.00001 };

test('after a crash and a restart the page resumes the run and clears its stale errors', async () => {
  const page = await newPage(ctx.browser);
  const sockets = [];
  page.on('websocket', (ws) => sockets.push(ws.url()));
  await openDashboard(page, ctx.server.url);
  await page.waitForFunction(() => window.__backstep.state.presetName === 'example1');
  for (const [k, v] of Object.entries(LONG)) await page.fill(`[data-path="sim.${k}"]`, String(v));
  await page.waitForFunction((sim) => Object.entries(sim).every(([k, v]) => window.__backstep.state.spec.sim[k] === v), LONG);
  await page.click('#run');
  await page.waitForFunction(() => { const r = window.__backstep.state.run; return r && r.samples > 50 && !r.final; }, null, { timeout: 60_000 });
  const id = await page.evaluate(() => window.__backstep.state.run.id);

  await ctx.server.crash();
  // The page notices, says so, and keeps trying.
  await page.waitForSelector('#conn:not([hidden])', { timeout: 20_000 });
  assert.match(await page.innerText('#conn'), /not answering.*Trying again in [\d.]+ s \(attempt \d+\)/);
  await page.waitForFunction(() => /reconnecting in [\d.]+ s \(attempt \d+\)/.test(document.querySelector('#status-line').textContent));
  const had = await page.evaluate(() => window.__backstep.state.run.samples);
  // Run while the server is away: a plain message, not "Failed to fetch".
  await page.click('#run');
  await page.waitForSelector('#validation .net-error');
  const err = await page.innerText('#validation .net-error');
  assert.match(err, /not answering/);
  assert.doesNotMatch(err, /Failed to fetch/);
  await page.waitForFunction(() => /attempt [3-9]/.test(document.querySelector('#conn').textContent), null, { timeout: 20_000 });
  await screenshot(page, 'recovery-1-server-away', { fullPage: false });

  ctx.server = await ctx.server.restart();
  await waitFinal(page, 180_000);
  const job = (await getJSON(`${ctx.server.url}/api/jobs/${id}`)).body;
  assert.equal(job.status, 'completed', 'the restarted server ran the job again');
  // The page resumed where it was: a later socket asked for the samples from a point > 0 on.
  const resumed = sockets.map((u) => Number(new URL(u).searchParams.get('from'))).filter((k) => k > 0);
  assert.ok(resumed.length >= 1 && resumed.every((k) => k >= had), `sockets: ${sockets.join(' ')}`);
  const run = await page.evaluate(() => ({ samples: window.__backstep.state.run.samples, t: Array.from(window.__backstep.state.run.cols.t), x1: Array.from(window.__backstep.state.run.cols.x1) }));
  assert.equal(run.samples, job.summary.samples);
  const { body: tr } = await getJSON(`${ctx.server.url}/api/jobs/${id}/trajectory`);
  assert.deepEqual(run.t, tr.columns.t, 'every sample once, in order');
  assert.deepEqual(run.x1, tr.columns.x1, 'the samples before the crash and after it are the same run');
  // Stale errors are gone once the server answers.
  await page.waitForSelector('#conn', { state: 'hidden' });
  assert.equal(await page.locator('#validation .net-error').count(), 0);
  assert.match(await page.innerText('#status-line'), /completed/);
  await screenshot(page, 'recovery-2-resumed', { fullPage: false });
  // Only the outage's own failed requests and socket errors were logged.
  assert.deepEqual(page.problems.filter((p) => !/ERR_CONNECTION_REFUSED|WebSocket|Failed to load resource|ERR_EMPTY_RESPONSE|ERR_CONNECTION_RESET/.test(p)), []);
  await page.context().close();
});
