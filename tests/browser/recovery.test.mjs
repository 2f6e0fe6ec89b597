// A server that goes away mid-run and comes back (the real process, killed with SIGKILL or
// stopped with SIGTERM as `docker stop` does, and started again on the same port and data
// folder): the page says so, retries with a growing delay, resumes the run's stream from the
// last sample it had, and clears stale errors; a run interrupted by a shutdown is followed
// through its re-run; a page that came up while the server was away asks until it answers.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { suite, setSim, newPage, screenshot, getJSON, openDashboard, waitFinal, finishedJob, startProxy } from './helpers.mjs';

// A grace of 0.2 s: a shutdown interrupts the long run below rather than waiting for it.
const ctx = suite({ own: true, keepData: true, args: ['--grace', '0.2'] });

/** What the outage itself logs in the page: refused requests and sockets, nothing else. */
const outageOnly = (problems) => problems.filter((p) => !/ERR_CONNECTION_REFUSED|WebSocket|Failed to load resource|ERR_EMPTY_RESPONSE|ERR_CONNECTION_RESET/.test(p));

/** The server up again if a test before this one left it stopped (each test stands alone). */
async function serverUp() {
  if (!ctx.server.running()) ctx.server = await ctx.server.restart();
}

/** Start a LONG run from the form and wait until it streams. */
async function startLong(page) {
  await page.waitForFunction(() => window.__backstep.state.presetName === 'example1');
  await setSim(page, LONG);
  await page.click('#run');
  await page.waitForFunction(() => { const r = window.__backstep.state.run; return r && r.samples > 50 && !r.final; }, null, { timeout: 60_000 });
  return page.evaluate(() => window.__backstep.state.run.id);
}

/** The page shows every sample of the job's stored trajectory, once and in order. */
async function assertWholeRun(page, id) {
  const job = (await getJSON(`${ctx.server.url}/api/jobs/${id}`)).body;
  assert.equal(job.status, 'completed', 'the restarted server ran the job again');
  const run = await page.evaluate(() => ({ samples: window.__backstep.state.run.samples, t: Array.from(window.__backstep.state.run.cols.t), x1: Array.from(window.__backstep.state.run.cols.x1) }));
  assert.equal(run.samples, job.summary.samples);
  const { body: tr } = await getJSON(`${ctx.server.url}/api/jobs/${id}/trajectory`);
  assert.deepEqual(run.t, tr.columns.t, 'every sample once, in order');
  assert.deepEqual(run.x1, tr.columns.x1, 'the samples before the outage and after it are the same run');
}

// 100 s at dt = 1e-5: ten million steps, some seconds of work, so the crash comes mid-run.
const LONG = { t_end: 100, dt: 0.00001, control_dt: 0.00001 };

test('after a crash and a restart the page resumes the run and clears its stale errors', async () => {
  const page = await newPage(ctx.browser);
  const sockets = [];
  page.on('websocket', (ws) => sockets.push(ws.url()));
  await openDashboard(page, ctx.server.url);
  const id = await startLong(page);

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
  await assertWholeRun(page, id);
  // The page resumed where it was: a later socket asked for the samples from a point > 0 on.
  const resumed = sockets.map((u) => Number(new URL(u).searchParams.get('from'))).filter((k) => k > 0);
  assert.ok(resumed.length >= 1 && resumed.every((k) => k >= had), `sockets: ${sockets.join(' ')}`);
  // Stale errors are gone once the server answers.
  await page.waitForSelector('#conn', { state: 'hidden' });
  assert.equal(await page.locator('#validation .net-error').count(), 0);
  assert.match(await page.innerText('#status-line'), /completed/);
  await screenshot(page, 'recovery-2-resumed', { fullPage: false });
  // Only the outage's own failed requests and socket errors were logged.
  assert.deepEqual(outageOnly(page.problems), []);
  await page.context().close();
});

test('a run interrupted by SIGTERM shows "interrupted", then the re-run after the restart, to its end', async () => {
  await serverUp();
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.server.url);
  const id = await startLong(page);
  // What `docker stop` sends: the server ends the run as interrupted and exits.
  const exit = await ctx.server.stop({ keepData: true });
  assert.equal(exit.code, 0, `a graceful exit: ${JSON.stringify(exit)}`);
  await page.waitForFunction(() => window.__backstep.state.run.status === 'interrupted', null, { timeout: 20_000 }).catch(async (e) => {
    const seen = await page.evaluate(() => ({ status: window.__backstep.state.run.status, line: document.querySelector('#status-line').textContent }));
    throw new Error(`${e.message}: the page shows ${JSON.stringify(seen)}`);
  });
  // Not final: the page says what happened and where, with the bar where the run stopped.
  assert.equal(await page.evaluate(() => window.__backstep.state.run.final), false);
  await page.waitForFunction(() => /Interrupted by a server restart at t = [\d.]+ s/.test(document.querySelector('#status-line').textContent));
  const at = await page.evaluate(() => ({ t: window.__backstep.state.run.interrupted.t, width: parseFloat(document.querySelector('#progress-fill').style.width) }));
  assert.ok(at.t > 0 && at.t < LONG.t_end, `interrupted at t = ${at.t}`);
  assert.ok(at.width > 0 && at.width < 100, `the bar at ${at.width} %, not full`);
  const stored = (await getJSON(`${ctx.server.url}/api/jobs/${id}`).catch(() => ({ body: null }))).body;
  assert.equal(stored, null, 'the server is away');
  // The page keeps trying, and says the run is still interrupted while it does.
  await page.waitForFunction(() => /Interrupted by a server restart.*reconnecting in [\d.]+ s \(attempt [2-9]/.test(document.querySelector('#status-line').textContent), null, { timeout: 20_000 });
  await screenshot(page, 'recovery-3-interrupted', { fullPage: false });

  ctx.server = await ctx.server.restart();
  // The page resubscribes and follows the re-run (running again, then to its end).
  await page.waitForFunction(() => ['queued', 'running'].includes(window.__backstep.state.run.status), null, { timeout: 60_000 });
  await waitFinal(page, 180_000);
  await assertWholeRun(page, id);
  assert.match(await page.innerText('#status-line'), /completed/);
  assert.equal(await page.evaluate(() => parseFloat(document.querySelector('#progress-fill').style.width)), 100);
  assert.deepEqual(outageOnly(page.problems), []);
  await page.context().close();
});

test('a page that comes up while the server is away, behind a proxy, asks until it answers, then shows its presets and the run', async () => {
  await serverUp();
  const done = await finishedJob(ctx.server.url, { preset: 'example1', overrides: { sim: { t_end: 2 } } });
  const { body: presets } = await getJSON(`${ctx.server.url}/api/presets`);
  // The reverse proxy of docs/LAB.md in front: 502 while the server is away.
  const proxy = await startProxy(() => ctx.server.url);
  const page = await newPage(ctx.browser);
  try {
    // The page and its scripts load; its first API request is held until the server has
    // stopped (SIGTERM), and then goes on to the proxy: it finds nobody behind it.
    let away;
    const gone = new Promise((r) => { away = r; });
    let asked;
    const held = new Promise((r) => { asked = r; });
    await page.route((u) => u.pathname.startsWith('/api/'), async (route) => {
      asked();
      await gone;
      await route.continue().catch(() => {});
    });
    await page.goto(`${proxy.url}/#/jobs/${done.id}`);
    await held;
    await ctx.server.stop({ keepData: true });
    assert.equal((await getJSON(`${proxy.url}/api/constants`)).status, 502, 'the proxy answers 502 meanwhile');
    away();
    await page.waitForSelector('#conn:not([hidden])', { timeout: 20_000 });
    assert.match(await page.innerText('#conn'), /not answering/);
    await page.waitForFunction(() => /attempt [2-9]/.test(document.querySelector('#conn').textContent), null, { timeout: 20_000 });
    assert.equal(await page.evaluate(() => window.__backstep.ready), false, 'the page waits for the server');

    ctx.server = await ctx.server.restart();
    await page.waitForFunction(() => window.__backstep.ready === true, null, { timeout: 60_000 });
    const names = (Array.isArray(presets) ? presets : presets.presets || []).map((p) => (typeof p === 'string' ? p : p.name));
    const options = await page.$$eval('#preset option', (os) => os.map((o) => o.value).filter(Boolean));
    assert.deepEqual(options.sort(), names.sort(), 'the presets, not an empty list');
    await waitFinal(page);
    assert.equal(await page.evaluate(() => window.__backstep.state.run.id), done.id);
    assert.match(await page.innerText('#run-title'), new RegExp(done.id.slice(0, 8)));
    await page.waitForSelector('#conn', { state: 'hidden' });
    assert.equal(await page.locator('#validation .errors').count(), 0, 'no error left behind');
    assert.deepEqual(outageOnly(page.problems).filter((p) => !/502/.test(p)), []);
  } finally {
    await page.context().close();
    await proxy.close();
  }
});
