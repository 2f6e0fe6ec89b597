// Browser tests of the sampled controller, convergence studies and the diagnostics of
// SPEC 6.1–6.4: the new form fields, a study from the form (its progress, its levels table
// and error plot against GET /api/jobs/ID, its URL and its history row), a rejected
// control_dt beside its field, and a run that does not settle.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import path from 'node:path';
import { suite, frames, newPage, screenshot, getJSON, openDashboard, finishedJob, waitFinal, outputDir } from './helpers.mjs';

const ctx = suite();

const five = (v) => String(Number(v.toPrecision(6)));
const noise422 = (page) => page.problems.filter((p) => !/status of 422/.test(p));

/** Wait until the study on screen has ended and shows its levels table. */
async function waitStudy(page, timeout = 180_000) {
  await page.waitForFunction(() => {
    const r = window.__backstep.state.run;
    return r && r.final && r.convergence && document.querySelector('#conv-levels');
  }, null, { timeout });
  await frames(page);
}

/** The levels table, the per-metric table and the error plot show the API's numbers. */
async function checkStudy(page, c) {
  const rows = page.locator('#conv-levels tbody tr');
  assert.equal(await rows.count(), c.levels.length);
  for (const [i, l] of c.levels.entries()) {
    const row = page.locator(`#conv-levels tr[data-level="${i}"]`);
    const cell = async (k) => JSON.parse(await row.locator(`td[data-k="${k}"]`).getAttribute('data-value'));
    assert.equal(JSON.parse(await row.getAttribute('data-dt')), l.dt, `level ${i} dt`);
    assert.equal(Number(await row.locator('td[data-k="steps"]').innerText()), l.steps, `level ${i} steps`);
    for (const [k, v] of Object.entries(l.metrics)) {
      assert.equal(await cell(k), v, `level ${i} ${k}`);
      assert.ok((await row.locator(`td[data-k="${k}"]`).innerText()).includes(five(v)), `level ${i} ${k} shows ${v}`);
    }
    assert.equal(await cell('strong_error'), l.strong_error, `level ${i} strong error`);
    assert.equal(await cell('completed'), l.completed, `level ${i} completed`);
    assert.equal(await row.locator('td[data-k="completed"]').innerText(), `${l.completed} / ${c.members}`);
  }
  for (const [k, ext] of Object.entries(c.extrapolated)) {
    const row = page.locator(`#conv-metrics tr[data-metric="${k}"]`);
    const cell = (x) => row.locator(`td[data-k="${x}"]`);
    assert.equal(JSON.parse(await cell('extrapolated').getAttribute('data-value')), ext, `${k} extrapolated`);
    assert.equal(JSON.parse(await cell('order').getAttribute('data-value')), c.observed_order[k], `${k} order`);
    assert.equal(JSON.parse(await cell('error').getAttribute('data-value')), c.error_estimate[k], `${k} error estimate`);
    assert.equal(await cell('method').getAttribute('data-value'), c.extrapolation[k], `${k} method`);
    const text = await row.innerText();
    if (c.extrapolation[k] === 'finest') assert.match(text, /finest/, `${k}: ${text}`);
    if (c.observed_order[k] == null) assert.match(text, /not observed/, `${k}: ${text}`);
    else assert.ok(text.includes(String(Number(c.observed_order[k].toPrecision(3)))), `${k} shows its order: ${text}`);
  }
  // The log-log plot: |M(dt) − extrapolated| of the two indices against dt, smallest dt first.
  const plot = await page.evaluate(() => {
    const u = window.__backstep.board.extra;
    return u && { data: u.data, distr: [u.scales.x.distr, u.scales.y.distr], labels: u.series.map((s) => s.label) };
  });
  assert.ok(plot, 'the error plot is drawn');
  assert.deepEqual(plot.distr, [3, 3], 'log scales on both axes');
  const lv = [...c.levels].sort((a, b) => a.dt - b.dt);
  assert.deepEqual(plot.data[0], lv.map((l) => l.dt));
  ['output_index', 'control_effort_index'].forEach((k, j) => {
    const want = lv.map((l) => { const d = Math.abs(l.metrics[k] - c.extrapolated[k]); return d > 0 ? d : null; });
    assert.deepEqual(plot.data[j + 1], want, k);
  });
}

test('the form offers control_dt, settling_dwell, the schemes and a convergence study, from the constants', async () => {
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.server.url);
  await page.waitForFunction(() => window.__backstep.state.presetName === 'example1');
  const { body: constants } = await getJSON(`${ctx.server.url}/api/constants`);
  for (const p of ['sim.control_dt', 'sim.settling_dwell', 'convergence.levels']) {
    assert.equal(await page.locator(`[data-path="${p}"]`).count(), 1, p);
    assert.equal(await page.locator(`.field[data-field="${p}"] > .help`).textContent(), constants.fields[p].description, p);
  }
  assert.deepEqual(await page.$$eval('select[data-path="sim.scheme"] option', (os) => os.map((o) => o.value)), constants.fields['sim.scheme'].values);
  assert.equal(await page.locator('details[data-section="convergence"] .sec-help').textContent(), constants.fields.convergence.description);
  // Levels set: a study; emptied: no `convergence` in the spec at all. Same for control_dt.
  await page.fill('[data-path="convergence.levels"]', '2');
  await page.waitForFunction(() => window.__backstep.state.spec.convergence?.levels === 2);
  await page.fill('[data-path="convergence.levels"]', '');
  await page.waitForFunction(() => !('convergence' in window.__backstep.state.spec));
  await page.fill('[data-path="sim.control_dt"]', '');
  await page.waitForFunction(() => !('control_dt' in window.__backstep.state.spec.sim));
  await page.waitForSelector('#validation .ok, #validation .warnings');
  assert.equal(await page.locator('#form .has-error').count(), 0);
  await page.selectOption('[data-path="sim.scheme"]', 'milstein');
  await page.waitForFunction(() => window.__backstep.state.spec.sim.scheme === 'milstein');
  assert.deepEqual(noise422(page), []);
  await page.context().close();
});

test('a rejected control_dt and levels show the service messages beside their fields', async () => {
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.server.url);
  await page.waitForFunction(() => window.__backstep.state.presetName === 'example1');
  const { status, body } = await getJSON(`${ctx.server.url}/api/validate`, {
    method: 'POST', headers: { 'content-type': 'application/json' },
    body: JSON.stringify({ preset: 'example1', overrides: { sim: { dt: 0.001, control_dt: 0.003 }, convergence: { levels: 9 } } }),
  });
  assert.equal(status, 422);
  const reason = (p) => body.error.details.find((d) => d.path === p)?.reason;
  assert.ok(reason('sim.control_dt') && reason('convergence.levels'), JSON.stringify(body.error.details));
  await page.fill('[data-path="sim.dt"]', '0.001');
  await page.fill('[data-path="sim.control_dt"]', '0.003');
  await page.fill('[data-path="convergence.levels"]', '9');
  for (const p of ['sim.control_dt', 'convergence.levels']) {
    await page.waitForSelector(`.field[data-field="${p}"] .field-error .problem`);
    const text = await page.locator(`.field[data-field="${p}"] .field-error`).innerText();
    assert.ok(text.includes(reason(p)), `beside ${p}: ${text}; server: ${reason(p)}`);
    assert.equal(await page.locator(`[data-path="${p}"].invalid`).count(), 1, p);
  }
  // Run starts nothing.
  const before = (await getJSON(`${ctx.server.url}/api/jobs`)).body.total;
  await page.click('#run');
  await page.waitForSelector('#validation .errors');
  assert.equal((await getJSON(`${ctx.server.url}/api/jobs`)).body.total, before);
  await page.locator('.field[data-field="sim.control_dt"]').evaluate((el) => el.scrollIntoView({ block: 'center' }));
  await screenshot(page, 'c2-rejected-control-dt', { fullPage: false });
  // An allowed period (dt times 4) clears it.
  await page.fill('[data-path="sim.control_dt"]', '0.004');
  await page.waitForSelector('.field[data-field="sim.control_dt"] .field-error .problem', { state: 'detached' });
  assert.deepEqual(noise422(page), []);
  await page.context().close();
});

test('a convergence study from the form streams its runs, then its levels, order and error plot equal the API', async () => {
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.server.url);
  await page.waitForFunction(() => window.__backstep.state.presetName === 'example1');
  // 4 members at dt, dt/2, dt/4 and dt/8 of 50 s: 16 runs, a few seconds.
  await page.fill('[data-path="ensemble.runs"]', '4');
  await page.fill('[data-path="convergence.levels"]', '3');
  await page.waitForFunction(() => { const s = window.__backstep.state.spec; return s.convergence?.levels === 3 && s.ensemble?.runs === 4; });
  await page.waitForSelector('#validation .ok, #validation .warnings');
  await page.click('#run');
  await page.waitForFunction(() => /^#\/jobs\//.test(location.hash));
  // Progress while it runs: some runs of 16 done, the bar between its ends.
  await page.waitForFunction(() => {
    const m = (document.querySelector('#conv-runs')?.textContent || '').match(/(\d+) \/ 16 runs done/);
    return m && +m[1] > 0 && +m[1] < 16;
  }, null, { timeout: 120_000, polling: 20 });
  const mid = await page.evaluate(() => ({ text: document.querySelector('#status-line').textContent, width: parseFloat(document.querySelector('#progress-fill').style.width), final: window.__backstep.state.run.final }));
  assert.match(mid.text, /running/);
  assert.match(mid.text, /4 members × 4 step sizes/);
  assert.ok(mid.width > 0 && mid.width < 100, `progress ${mid.width}%`);
  assert.equal(mid.final, false);
  assert.equal(await page.locator('#conv-levels').count(), 0, 'no table before the end');
  await screenshot(page, 'c3a-convergence-running', { fullPage: false });
  await waitStudy(page);
  const id = await page.evaluate(() => window.__backstep.state.run.id);
  assert.equal(await page.evaluate(() => window.__backstep.state.run.via), 'stream');
  const { body: job } = await getJSON(`${ctx.server.url}/api/jobs/${id}`);
  assert.equal(job.status, 'completed');
  assert.deepEqual(job.spec.convergence, { levels: 3 });
  assert.equal(job.progress.runs, 16);
  const c = job.convergence;
  assert.equal(c.levels.length, 4);
  assert.equal(c.members, 4);
  assert.match(await page.locator('#conv-runs').innerText(), /16 \/ 16 runs done/);
  assert.equal(await page.evaluate(() => document.querySelector('#progress-fill').style.width), '100%');
  await checkStudy(page, c);
  // The history lists it as a study, with its link.
  await page.waitForSelector(`#history-table tr[data-job="${id}"] .badge.conv`);
  assert.equal(await page.locator(`#history-table tr[data-job="${id}"] a[href="#/jobs/${id}"]`).count(), 1);
  await screenshot(page, 'c3b-convergence-done');
  await page.locator('#summary').screenshot({ path: path.join(outputDir, 'c3c-convergence-tables.png') });
  await page.locator('.plot-card[data-plot="conv"]').screenshot({ path: path.join(outputDir, 'c3d-convergence-plot.png') });
  // Its URL reopens it in a new page, from the stored job, with its spec in the form.
  const page2 = await newPage(ctx.browser);
  await openDashboard(page2, `${ctx.server.url}/#/jobs/${id}`);
  await waitStudy(page2);
  assert.notEqual(await page2.evaluate(() => window.__backstep.state.run.via), 'stream');
  await checkStudy(page2, c);
  assert.equal(await page2.inputValue('[data-path="convergence.levels"]'), '3');
  assert.equal(await page2.locator(`#history-table tr[data-job="${id}"] .badge.conv`).count(), 1);
  assert.deepEqual(noise422(page), []);
  assert.deepEqual(page2.problems, []);
  await page.context().close();
  await page2.context().close();
});

test('a one-level study says "finest" where no order could be observed', async () => {
  const job = await finishedJob(ctx.server.url, { preset: 'example1', overrides: { sim: { t_end: 5 }, convergence: { levels: 1 } } });
  const c = job.convergence;
  assert.ok(Object.values(c.extrapolation).every((m) => m === 'finest'), JSON.stringify(c.extrapolation));
  const page = await newPage(ctx.browser);
  await openDashboard(page, `${ctx.server.url}/#/jobs/${job.id}`);
  await waitStudy(page);
  await checkStudy(page, c);
  assert.equal(await page.locator('#conv-metrics td[data-k="method"]:has-text("finest")').count(), Object.keys(c.extrapolated).length);
  assert.match(await page.innerText('#status-line'), /2 \/ 2 runs done \(1 member × 2 step sizes\)/);
  assert.deepEqual(page.problems, []);
  await page.context().close();
});

test('example1 does not settle: the summary says so, with max V, the control gain flagged, and V plotted', async () => {
  const job = await finishedJob(ctx.server.url, { preset: 'example1' });
  const s = job.summary;
  assert.equal(s.settled, false, 'example1 leaves the band near t_end');
  assert.equal(s.settling_time, null);
  const page = await newPage(ctx.browser);
  await openDashboard(page, `${ctx.server.url}/#/jobs/${job.id}`);
  await waitFinal(page);
  await frames(page);
  const row = (k) => page.locator(`#summary-table tr[data-metric="${k}"]`);
  assert.equal(await row('settling_time').locator('td').innerText(), 'not settled');
  assert.equal(await row('settled').locator('td').innerText(), 'no');
  assert.equal(JSON.parse(await row('max_blf').getAttribute('data-value')), s.max_blf);
  assert.ok((await row('max_blf').locator('td').innerText()).includes(five(s.max_blf)));
  const gain = await row('min_control_gain').locator('td').innerText();
  assert.ok(gain.includes(five(s.min_control_gain)) && gain.includes(`t = ${Number(s.min_control_gain_time.toPrecision(5))} s`), gain);
  assert.equal(s.min_control_gain <= 0, /≤ 0/.test(gain), `flagged exactly when ≤ 0: ${gain}`);
  assert.equal(await row('min_control_gain').evaluate((el) => el.classList.contains('flagged')), s.min_control_gain <= 0);
  // V is drawn below z₁…zₙ with every sample.
  const v = (await page.evaluate(() => window.__backstep.stats())).find((p) => p.plot === 'z1').charts.at(-1);
  assert.equal(v.length, 1);
  assert.match(v[0].label, /^V = /);
  assert.equal(v[0].points, s.samples);
  // The history says it too.
  assert.equal(await page.locator(`#history-table tr[data-job="${job.id}"] td:has-text("not settled")`).count(), 1);
  await page.locator('#summary').screenshot({ path: path.join(outputDir, 'c5-not-settled-summary.png') });
  await page.locator('.plot-card[data-plot="z1"]').screenshot({ path: path.join(outputDir, 'c5b-errors-and-V.png') });
  assert.deepEqual(page.problems, []);
  await page.context().close();
});
