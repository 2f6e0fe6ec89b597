// Browser tests of the ensemble view (SPEC 5.5): a paired ensemble configured in the
// form, its band plots, the statistics and paired-differences tables, the URL and the history.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { suite, frames, newPage, screenshot, getJSON, openDashboard, finishedJob, submitJob } from './helpers.mjs';

const ctx = suite();

/** The paired ensemble the first test configures through the form, made through the API. */
const PAIRED = { preset: 'example1', overrides: { sim: { t_end: 5 }, ensemble: { runs: 20, seed: 7 }, compare: [{ name: 'beta_1', overrides: { controller: { beta: 1 } } }] } };

/** Wait until the ensemble on screen has finished and drawn its bands. */
async function waitEnsemble(page, timeout = 120_000) {
  await page.waitForFunction(() => {
    const r = window.__backstep.state.run;
    return r && r.final && r.stats && r.stats.bands && document.querySelector('#diff-table, #stats-table');
  }, null, { timeout });
  await frames(page);
}

/** Compare the table row's data and text with the API's statistics of one variant and metric. */
async function checkStatRow(page, variant, metric, expected) {
  const row = page.locator(`#stats-table tr[data-variant="${variant}"][data-metric="${metric}"]`);
  assert.equal(await row.count(), 1, `${variant} ${metric} row`);
  const mean = JSON.parse(await row.locator('td[data-mean]').getAttribute('data-mean'));
  const ci = JSON.parse(await row.locator('td[data-ci]').getAttribute('data-ci'));
  assert.equal(mean, expected.mean, `${variant} ${metric} mean`);
  assert.deepEqual(ci, expected.ci95, `${variant} ${metric} ci95`);
  // What is shown is that value to 5 significant digits.
  const text = await row.innerText();
  const five = (v) => String(Number(v.toPrecision(5)));
  assert.ok(text.includes(five(expected.mean)), `${text} shows the mean ${expected.mean}`);
  assert.ok(text.includes(five(expected.ci95[0])) && text.includes(five(expected.ci95[1])), `${text} shows the CI ${expected.ci95}`);
}

test('a paired ensemble through the form: bands, statistics and differences equal the API', async () => {
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.server.url);
  await page.selectOption('#preset', 'example1');
  await page.waitForFunction(() => window.__backstep.state.presetName === 'example1' && window.__backstep.state.spec);
  await page.fill('[data-path="sim.t_end"]', '5');
  // The one-click example sets the variant and a 20-member ensemble; then set the runs by hand.
  await page.click('button:has-text("finite-time vs β = 1")');
  await page.waitForSelector('[data-path="compare[0].overrides"]');
  assert.equal(await page.inputValue('[data-path="compare[0].name"]'), 'beta_1');
  assert.deepEqual(JSON.parse(await page.inputValue('[data-path="compare[0].overrides"]')), { controller: { beta: 1 } });
  await page.fill('[data-path="ensemble.runs"]', '20');
  await page.fill('[data-path="ensemble.seed"]', '7');
  const spec = await page.evaluate(() => window.__backstep.state.spec);
  assert.deepEqual(spec.ensemble, { runs: 20, seed: 7 });
  await page.waitForSelector('#validation .ok, #validation .warnings');
  await screenshot(page, 'e1-ensemble-form', { fullPage: false });
  await page.click('#run');
  await page.waitForFunction(() => /^#\/jobs\//.test(location.hash));
  await waitEnsemble(page);
  const ensembleId = await page.evaluate(() => window.__backstep.state.run.id);

  const { status, body: job } = await getJSON(`${ctx.server.url}/api/jobs/${ensembleId}`);
  assert.equal(status, 200);
  assert.deepEqual(job.spec.ensemble, { runs: 20, seed: 7 });
  assert.equal(job.spec.compare[0].overrides.controller.beta, 1);
  const st = job.statistics;
  assert.ok(st && st.bands && st.variants.base && st.variants.beta_1, 'the job carries statistics');

  // Progress: every member done.
  assert.match(await page.locator('#members').innerText(), /20 \/ 20 members done/);
  assert.equal(await page.evaluate(() => document.querySelector('#progress-fill').style.width), '100%');

  // Band plots: y − y_d, each x_i, u; every series has as many points as bands.t.
  const plots = await page.evaluate(() => window.__backstep.stats());
  assert.deepEqual(plots.map((p) => p.plot), ['e', 'x', 'u']);
  assert.equal(plots[1].charts.length, 2, 'one chart per state');
  const nT = st.bands.base.t.length;
  for (const p of plots) {
    for (const c of p.charts) {
      assert.equal(c.length, 8, `${p.plot}: mean, median, 5% and 95% of two variants`);
      for (const s of c) assert.equal(s.points, nT, `${p.plot} ${s.label}`);
    }
  }
  // The plotted mean is the server's mean.
  const plotted = await page.evaluate(() => {
    const c = window.__backstep.board.cards[0].charts[0];
    const i = c.u.series.findIndex((s) => s.label.startsWith('beta_1: mean'));
    return { t: c.u.data[0], mean: c.u.data[i] };
  });
  assert.deepEqual(plotted.t, st.bands.base.t);
  assert.deepEqual(plotted.mean, st.bands.beta_1.e.mean);
  // Shaded 5–95% bands: one per variant on every chart.
  const bands = await page.evaluate(() => window.__backstep.board.allCharts().map((c) => (c.u.bands || []).length));
  assert.ok(bands.every((n) => n === 2), `bands per chart: ${bands}`);
  // Each variant's band in its own colour; one legend entry a variant (and t), not 8.
  const look = await page.evaluate(() => window.__backstep.board.allCharts().map((c) => ({
    fills: c.u.bands.map((b, i) => (typeof b.fill === 'function' ? b.fill(c.u, i) : b.fill)),
    legend: [...c.u.root.querySelectorAll('.u-legend .u-series')].filter((r) => r.style.display !== 'none').map((r) => r.textContent.trim().split(/\s/)[0]),
  })));
  for (const l of look) {
    assert.equal(new Set(l.fills).size, 2, `fills ${l.fills}`);
    assert.deepEqual(l.legend.slice(1).map((x) => x.replace(/:$/, '')), ['base', 'beta_1']);
  }
  // y − y_d on its own scale: the axis fits the band, far inside ±kb1.
  const eScale = await page.evaluate(() => { const u = window.__backstep.board.cards[0].charts[0].u; return [u.scales.y.min, u.scales.y.max]; });
  const kb1 = job.spec.controller.kb[0];
  const eAll = ['base', 'beta_1'].flatMap((v) => [...st.bands[v].e.q05, ...st.bands[v].e.q95]);
  assert.ok(eScale[1] - eScale[0] < 1.5 * (Math.max(...eAll) - Math.min(...eAll)), `e axis ${eScale}`);
  assert.ok(eScale[1] < kb1, `e axis ${eScale} against kb1 = ${kb1}`);

  // The statistics table equals the API for output_index (and a few more).
  for (const v of ['base', 'beta_1']) {
    await checkStatRow(page, v, 'output_index', st.variants[v].output_index);
    await checkStatRow(page, v, 'control_effort_index', st.variants[v].control_effort_index);
    await checkStatRow(page, v, 'max_abs_x[1]', st.variants[v].max_abs_x[1]);
    const p = page.locator(`#stats-table tr[data-variant="${v}"][data-metric="p_barrier_crossed"]`);
    assert.deepEqual(JSON.parse(await p.locator('td[data-ci]').getAttribute('data-ci')), st.variants[v].p_barrier_crossed.ci95, 'Wilson interval');
    assert.ok(await page.locator(`#stats-table tr[data-variant="${v}"][data-metric="p_state_violation"]`).count() === 1);
    // A metric only some members have says over how many: "n of N", flagged.
    for (const metric of ['settling_time', 'state_violation_time']) {
      const { n } = st.variants[v][metric];
      const cell = page.locator(`#stats-table tr[data-variant="${v}"][data-metric="${metric}"] td[data-n]`);
      assert.equal(await cell.textContent(), n < st.runs ? `${n} of ${st.runs}` : String(n), metric);
      assert.equal(await cell.evaluate((e) => e.classList.contains('flag')), n < st.runs, metric);
    }
  }

  // Paired differences: base − beta_1, each marked whether its CI excludes 0.
  const d = st.differences.find((x) => x.a === 'base' && x.b === 'beta_1');
  for (const metric of ['output_index', 'control_effort_index']) {
    const row = page.locator(`#diff-table tr[data-a="base"][data-b="beta_1"][data-metric="${metric}"]`);
    assert.equal(await row.count(), 1);
    assert.equal(JSON.parse(await row.getAttribute('data-mean')), d[metric].mean);
    assert.deepEqual(JSON.parse(await row.getAttribute('data-ci')), d[metric].ci95);
    const excludes = d[metric].ci95[0] > 0 || d[metric].ci95[1] < 0;
    assert.equal(await row.getAttribute('data-excludes0'), String(excludes));
    assert.match(await row.innerText(), excludes ? /excludes 0/ : /includes 0/);
  }
  await screenshot(page, 'e2-ensemble-view');
  await page.addStyleTag({ content: '.top { position: static !important; }' });
  await page.locator('#summary').screenshot({ path: 'tests/browser/output/e3-ensemble-tables.png' });

  // The history shows the job as an ensemble, with no overlay checkbox.
  await page.waitForSelector(`#history-table tr[data-job="${ensembleId}"] .badge.ens`);
  const hist = page.locator(`#history-table tr[data-job="${ensembleId}"]`);
  assert.match(await hist.innerText(), /ensemble ×20 · 2 variants/);
  assert.ok(await hist.locator('input[type=checkbox]').isDisabled());
  assert.deepEqual(page.problems, []);
  await page.context().close();
});

test('the job URL reopens the ensemble view', async () => {
  const ensembleId = (await finishedJob(ctx.server.url, PAIRED)).id;
  const page = await newPage(ctx.browser);
  await openDashboard(page, `${ctx.server.url}/#/jobs/${ensembleId}`);
  await waitEnsemble(page);
  const { body: job } = await getJSON(`${ctx.server.url}/api/jobs/${ensembleId}`);
  await checkStatRow(page, 'base', 'output_index', job.statistics.variants.base.output_index);
  assert.equal(await page.locator('#diff-table tr[data-metric="output_index"]').count(), 1);
  const plots = await page.evaluate(() => window.__backstep.stats());
  assert.equal(plots[0].charts[0][0].points, job.statistics.bands.base.t.length);
  // The form shows the job's ensemble and variant, ready to re-run.
  assert.equal(await page.inputValue('[data-path="ensemble.runs"]'), '20');
  assert.equal(await page.inputValue('[data-path="compare[0].name"]'), 'beta_1');
  await screenshot(page, 'e4-ensemble-reopened', { fullPage: false });
  assert.deepEqual(page.problems, []);
  await page.context().close();
});

test('one member opens in the five single-run plots: its trajectory, its CSV, its output index within the ensemble', async () => {
  const ensembleId = (await finishedJob(ctx.server.url, PAIRED)).id;
  const page = await newPage(ctx.browser);
  await openDashboard(page, `${ctx.server.url}/#/jobs/${ensembleId}`);
  await waitEnsemble(page);
  const { body: job } = await getJSON(`${ctx.server.url}/api/jobs/${ensembleId}`);
  assert.deepEqual(job.ensemble, { runs: 20, variants: ['base', 'beta_1'] });
  const member = 13;
  const variant = 'beta_1';
  await page.fill('#member-k', String(member));
  await page.selectOption('#member-variant', variant);
  await page.click('#open-member');
  await page.waitForFunction(() => { const m = window.__backstep.state.run.member; return m && m.run; }, null, { timeout: 60_000 });
  await frames(page);
  const { status, body: tr } = await getJSON(`${ctx.server.url}/api/jobs/${ensembleId}/trajectory?member=${member}&variant=${variant}`);
  assert.equal(status, 200);
  const n = tr.columns.t.length;
  assert.ok(n > 1, `the member has ${n} samples`);
  // The normal five plots, every series with every sample of the member.
  const plots = await page.evaluate(() => window.__backstep.stats());
  assert.deepEqual(plots.map((p) => p.plot), ['y', 'z1', 'x', 'theta', 'u', 'phase', 'loop']);
  const plotted = await page.evaluate(() => {
    const u = window.__backstep.board.cards[0].charts[0].u;
    return { t: u.data[0], y: u.data[u.series.findIndex((s) => /^y = x/.test(s.label))] };
  });
  assert.equal(plotted.t.length, n, 'the plotted t column is the member trajectory');
  assert.deepEqual(plotted.t, tr.columns.t);
  assert.deepEqual(plotted.y, tr.columns.x1);
  for (const p of plots) for (const c of p.charts) for (const s of c) assert.equal(s.points, n, `${p.plot} ${s.label}`);
  // Its output index, Σ (y − y_d)² over the samples, lies within the ensemble's [min, max].
  const oi = tr.columns.x1.reduce((a, y, i) => a + (y - tr.columns.yd[i]) ** 2, 0);
  const { min, max } = job.statistics.variants[variant].output_index;
  const tol = 1e-9 * Math.max(1, Math.abs(oi));
  assert.ok(oi >= min - tol && oi <= max + tol, `output_index ${oi} outside [${min}, ${max}]`);
  assert.match(await page.locator('#status-line').innerText(), new RegExp(`${variant} member ${member}, ${n} samples`));
  // The member's CSV link.
  const href = await page.getAttribute('#member-pick a[download$=".csv"]', 'href');
  assert.equal(href, `/api/jobs/${ensembleId}/trajectory?member=${member}&variant=${variant}&format=csv`);
  const csv = await fetch(`${ctx.server.url}${href}`).then((r) => r.text());
  assert.equal(csv.trim().split('\n').length, n + 1);
  await screenshot(page, 'e8-member-view');
  await page.locator('#runbar').screenshot({ path: 'tests/browser/output/e8b-member-picker.png' });
  // A member outside 0..N-1 is named in the picker; the bands come back.
  await page.click('text=Back to bands');
  await frames(page);
  assert.deepEqual((await page.evaluate(() => window.__backstep.stats())).map((p) => p.plot), ['e', 'x', 'u']);
  await page.fill('#member-k', '20');
  await page.click('#open-member');
  await page.waitForSelector('#member-pick .error');
  assert.match(await page.innerText('#member-pick .error'), /not_found/);
  assert.deepEqual((await page.evaluate(() => window.__backstep.stats())).map((p) => p.plot), ['e', 'x', 'u']);
  await page.locator('#runbar').screenshot({ path: 'tests/browser/output/e9-member-error.png' });
  assert.deepEqual(page.problems.filter((p) => !/status of 404/.test(p)), []);
  await page.context().close();
});

test('a running ensemble shows its members done in the history', async () => {
  // 2 x 4000 members of 20 s: far longer than the test watches it; it is cancelled at the end.
  const job = await submitJob(ctx.server.url, { preset: 'example1', overrides: { sim: { t_end: 20 }, ensemble: { runs: 4000, seed: 5 }, compare: [{ name: 'beta_1', overrides: { controller: { beta: 1 } } }] } });
  assert.deepEqual(job.ensemble, { runs: 4000, variants: ['base', 'beta_1'] });
  const page = await newPage(ctx.browser);
  try {
    await openDashboard(page, ctx.server.url);
    const row = page.locator(`#history-table tr[data-job="${job.id}"]`);
    await row.waitFor();
    // Marked as an ensemble from the start (queued or running), then its members done.
    assert.match(await row.innerText(), /ensemble ×4000 · 2 variants/);
    await page.waitForFunction((id) => {
      const m = document.querySelector(`#history-table tr[data-job="${id}"] .members`);
      return m && /^ *[1-9]\d*\/4000 members$/.test(m.textContent);
    }, job.id, { timeout: 60_000 });
    const text = await row.locator('.members').innerText();
    const { body: now } = await getJSON(`${ctx.server.url}/api/jobs/${job.id}`);
    assert.equal(now.progress.runs, 4000);
    assert.ok(Number(text.trim().split('/')[0]) <= now.progress.runs_done, `${text} vs ${now.progress.runs_done}`);
    await row.scrollIntoViewIfNeeded();
    await screenshot(page, 'e10-history-running-ensemble', { fullPage: false });
    assert.deepEqual(page.problems, []);
  } finally {
    await getJSON(`${ctx.server.url}/api/jobs/${job.id}`, { method: 'DELETE' });
    await page.context().close();
  }
});

test('the ensemble streams its progress and running statistics, and can be cancelled from the page', async () => {
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.server.url);
  // 4000 members of 20 s take far longer than the test watches: progress frames arrive
  // well before the end, and the test cancels the rest.
  const runs = 4000;
  await page.click('#rawjson summary');
  await page.fill('#json', JSON.stringify({ ...(await page.evaluate(() => window.__backstep.state.spec)), ensemble: { runs, seed: 3 }, sim: { ...(await page.evaluate(() => window.__backstep.state.spec.sim)), t_end: 20 } }));
  await page.waitForFunction((n) => window.__backstep.state.spec.ensemble && window.__backstep.state.spec.ensemble.runs === n, runs);
  await page.click('#run');
  await page.waitForFunction(() => /^#\/jobs\//.test(location.hash));
  // The status line and its bar follow the stream a few times a second (run.js), the
  // statistics table at every frame: the page records what it shows at each change of the
  // bar or the summary box until both have moved, the run has ended, or 60 s have passed.
  const seen = await page.evaluate((runs) => new Promise((resolve) => {
    const seen = [];
    const moving = (x) => x.rows === 1 && x.w !== '0%' && x.w !== '100%';
    const record = () => {
      const r = window.__backstep.state.run;
      const s = r && { done: r.ensemble && r.ensemble.done, final: r.final, rows: document.querySelectorAll('#stats-table tr[data-metric="output_index"]').length, w: document.querySelector('#progress-fill').style.width };
      if (s) seen.push(s);
      if (s?.final) { finish(); return; }
      const partial = seen.filter((x) => x.done > 0 && x.done < runs && x.rows === 1);
      if (new Set(partial.map((x) => x.done)).size >= 2 && partial.some(moving)) finish();
    };
    const changes = new MutationObserver(record);
    const timer = setTimeout(() => finish(), 60_000);
    function finish() { clearTimeout(timer); changes.disconnect(); resolve(seen); }
    changes.observe(document.querySelector('#progress-fill'), { attributes: true });
    changes.observe(document.querySelector('#summary'), { childList: true, subtree: true });
    changes.observe(document.querySelector('#status-line'), { childList: true, subtree: true, characterData: true });
    record();
  }), runs);
  const moving = (x) => x.rows === 1 && x.w !== '0%' && x.w !== '100%';
  const partial = seen.filter((s) => !s.final && s.done > 0 && s.done < runs);
  assert.ok(partial.length > 0, `progress before the end: ${JSON.stringify(seen.slice(-3))}`);
  assert.ok(new Set(partial.map((s) => s.done)).size >= 2, 'the members done go up while it runs');
  assert.ok(partial.some(moving), 'running statistics and a moving bar');
  await page.click('#run-actions button:has-text("Cancel")');
  await page.waitForFunction(() => window.__backstep.state.run.final, null, { timeout: 60_000 });
  const id = await page.evaluate(() => window.__backstep.state.run.id);
  const { body: job } = await getJSON(`${ctx.server.url}/api/jobs/${id}`);
  assert.equal(job.status, 'cancelled');
  assert.equal(await page.evaluate(() => window.__backstep.state.run.status), 'cancelled');
  assert.ok(job.progress.runs_done < runs, `${job.progress.runs_done} of ${runs} members ran`);
  assert.deepEqual(page.problems, []);
  await page.context().close();
});

test('an ensemble of one variant shows its statistics and no differences', async () => {
  const job = await finishedJob(ctx.server.url, { preset: 'example1', overrides: { sim: { t_end: 2 }, ensemble: { runs: 10, seed: 3 } } });
  const page = await newPage(ctx.browser);
  await openDashboard(page, `${ctx.server.url}/#/jobs/${job.id}`);
  await waitEnsemble(page);
  const row = page.locator('#stats-table tr[data-variant="base"][data-metric="output_index"]');
  assert.equal(JSON.parse(await row.locator('td[data-mean]').getAttribute('data-mean')), job.statistics.variants.base.output_index.mean);
  assert.equal(await page.locator('#diff-table').count(), 0);
  assert.match(await page.locator('#summary').innerText(), /add a variant/);
  await screenshot(page, 'e5-single-variant', { fullPage: false });
  assert.deepEqual(page.problems, []);
  await page.context().close();
});

test('variants editor: add, edit, remove; a bad patch is flagged and a server problem shows beside it', async () => {
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.server.url);
  await page.click('button:has-text("+ variant")');
  await page.waitForSelector('[data-path="compare[0].overrides"]');
  await page.fill('[data-path="compare[0].overrides"]', '{"controller": {');
  await page.waitForSelector('[data-path="compare[0].overrides"].invalid');
  await page.fill('[data-path="compare[0].overrides"]', '{"controller": {"beta": 7}}');
  await page.waitForSelector('.field[data-field="compare"] .field-error .problem');
  assert.match(await page.locator('.field[data-field="compare"] .field-error').innerText(), /compare\[0\]\.overrides\.controller\.beta/);
  await page.screenshot({ path: 'tests/browser/output/e6-variant-error.png' });
  await page.fill('[data-path="compare[0].name"]', 'base');
  await page.waitForFunction(() => [...document.querySelectorAll('.problem')].some((p) => /compare\[0\]\.name/.test(p.textContent)));
  await page.click('.variants button[title="Remove this variant"]');
  await page.waitForFunction(() => !('compare' in window.__backstep.state.spec));
  await page.waitForSelector('.field[data-field="compare"] .field-error .problem', { state: 'detached' });
  // Runs empty again = a single run: no ensemble in the spec.
  await page.fill('[data-path="ensemble.runs"]', '3');
  await page.waitForFunction(() => window.__backstep.state.spec.ensemble && window.__backstep.state.spec.ensemble.runs === 3);
  await page.fill('[data-path="ensemble.runs"]', '');
  await page.waitForFunction(() => !('ensemble' in window.__backstep.state.spec));
  assert.deepEqual(page.problems.filter((p) => !/status of 422/.test(p)), []);
  await page.context().close();
});

test('a comparison without an ensemble is one paired member: no intervals, no errors', async () => {
  const job = await submitJob(ctx.server.url, { preset: 'example1', overrides: { sim: { t_end: 2 }, compare: [{ name: 'beta_1', overrides: { controller: { beta: 1 } } }] } });
  const page = await newPage(ctx.browser);
  await page.goto(`${ctx.server.url}/#/jobs/${job.id}`);
  await page.waitForFunction(() => window.__backstep && window.__backstep.ready === true);
  await waitEnsemble(page);
  const { body: done } = await getJSON(`${ctx.server.url}/api/jobs/${job.id}`);
  const row = page.locator('#stats-table tr[data-variant="beta_1"][data-metric="output_index"]');
  assert.equal(JSON.parse(await row.locator('td[data-mean]').getAttribute('data-mean')), done.statistics.variants.beta_1.output_index.mean);
  assert.equal(await page.locator('#diff-table tr[data-metric="output_index"]').count(), 1);
  await page.check('#big');
  await frames(page);
  await screenshot(page, 'e7-compare-one-member-projector', { fullPage: false });
  await page.uncheck('#big');
  assert.equal((await page.evaluate(() => window.__backstep.stats())).length, 3, 'the projector view keeps the band plots');
  assert.deepEqual(page.problems, []);
  await page.context().close();
});
