// Browser tests of sweeps and tuning (SPEC 6.5): a finished sweep's view (its points table,
// the line with bands for one axis, the heat map for two, the Pareto plot whose points
// match the API's fronts) and a click on a point opening that point's runs; a tuning run's
// progress plot of the best so far; the sweep and tuning forms submitting the study they
// show, a running sweep named as one in the history, and axe-core over the new views.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import { suite, newPage, screenshot, getJSON, openDashboard, finishedJob, submitJob, axeProblems, SLOW_RUN } from './helpers.mjs';

const ctx = suite();

const example1 = (overrides) => ({ preset: 'example1', overrides: { sim: { t_end: 1.0 }, ...overrides } });

/** A study chart's uPlot as data: x, each series by label, bands, tick labels per axis, the x scale. */
function chartOf(page, selector) {
  return page.evaluate((sel) => {
    const card = document.querySelector(sel);
    const u = card.uplot;
    return {
      x: Array.from(u.data[0]), bands: (u.bands || []).length, xdistr: u.scales.x.distr, xlabel: u.axes[0].label,
      series: Object.fromEntries(u.series.slice(1).map((s, i) => [s.label, Array.from(u.data[i + 1])])),
      ticks: u.axes.map((a) => (a._values || []).map(String)), points: card.points || [],
      width: card.getBoundingClientRect().width, height: u.height,
    };
  }, selector);
}

/** Click, with the mouse, where a point of the Pareto plot is drawn. */
async function clickPoint(page, selector, index, variant) {
  const card = page.locator(selector);
  await card.scrollIntoViewIfNeeded();
  const at = await card.evaluate((el, [i, v]) => {
    const q = el.points.find((p) => p.index === i && p.variant === v);
    const box = el.uplot.over.getBoundingClientRect();
    return { x: box.left + el.uplot.valToPos(q.x, 'x'), y: box.top + el.uplot.valToPos(q.y, 'y') };
  }, [index, variant]);
  await page.mouse.click(at.x, at.y);
}

async function openView(page, id, selector) {
  await openDashboard(page, ctx.server.url);
  await page.evaluate((id) => { location.hash = `#/jobs/${id}`; }, id);
  await page.waitForSelector(selector, { timeout: 60_000 });
}

test('a one-axis sweep shows its points, bands and fronts; a point opens its runs', async () => {
  const job = await finishedJob(ctx.server.url, example1({
    ensemble: { runs: 3, seed: 2 },
    compare: [{ name: 'beta1', overrides: { controller: { beta: 1 } } }],
    sweep: { axes: [{ path: 'controller.lambda.0', lo: 3, hi: 12, points: 4, scale: 'log' }] },
  }));
  assert.equal(job.status, 'completed');
  const page = await newPage(ctx.browser);
  await openView(page, job.id, '#sweep-points');
  assert.equal(await page.locator('#sweep-points tbody tr').count(), 4 * 2);
  // uPlot, as the run views: one mean line and one 95 % band per variant, the means those
  // of the API in the axis' order; a log axis spaced and labelled as one, with at least
  // four labelled ticks an axis.
  const line = await chartOf(page, '#sweep-line');
  assert.equal(line.bands, 2);
  const byValue = [...job.sweep.points].sort((a, b) => a.values['controller.lambda.0'] - b.values['controller.lambda.0']);
  assert.deepEqual(line.x, byValue.map((p) => p.values['controller.lambda.0']));
  for (const v of ['base', 'beta1']) {
    assert.deepEqual(line.series[`mean (${v})`], byValue.map((p) => p.statistics.variants[v].output_index.mean), v);
    assert.deepEqual(line.series[`95 % lower (${v})`], byValue.map((p) => p.statistics.variants[v].output_index.ci95[0]), v);
  }
  assert.equal(line.xdistr, 3, 'the log axis is a log scale');
  assert.match(line.xlabel, /controller\.lambda\.0 \(log scale\)/);
  for (const [axis, ticks] of line.ticks.entries()) assert.ok(ticks.filter(Boolean).length >= 4, `axis ${axis}: ${ticks}`);
  // The filled points of the Pareto plot are the API's fronts, at the API's means.
  const pareto = await chartOf(page, '#sweep-pareto');
  for (const v of ['base', 'beta1']) {
    const shown = pareto.points.filter((q) => q.variant === v && q.front).map((q) => q.index).sort();
    assert.deepEqual(shown, [...job.sweep.pareto[v]].sort());
    const filled = pareto.series[`${v}: on the front`].filter((y) => y != null).sort((a, b) => a - b);
    assert.deepEqual(filled, job.sweep.pareto[v].map((i) => job.sweep.points[i].statistics.variants[v].output_index.mean).sort((a, b) => a - b), v);
  }
  for (const [axis, ticks] of pareto.ticks.entries()) assert.ok(ticks.filter(Boolean).length >= 4, `pareto axis ${axis}: ${ticks}`);
  assert.match(await page.innerText('#study-end'), /all 4 points finished/);
  const first = job.sweep.points[0];
  const shownMean = await page.locator('#sweep-points tbody tr[data-index="0"][data-variant="base"] td[data-k="output_index"]').textContent();
  assert.ok(shownMean.length > 0);
  await screenshot(page, 'sweep-one-axis');
  // A click on a point submits its spec as an ensemble job and opens it: the same numbers.
  const index = job.sweep.pareto.base[0];
  await clickPoint(page, '#sweep-pareto', index, 'base');
  await page.waitForFunction((old) => /#\/jobs\//.test(location.hash) && !location.hash.includes(old), job.id, { timeout: 30_000 });
  const opened = await page.evaluate(() => location.hash.split('/').pop());
  const { body: point } = await getJSON(`${ctx.server.url}/api/jobs/${opened}`);
  assert.equal(point.spec.sweep, undefined);
  assert.equal(point.spec.controller.lambda[0], job.sweep.points[index].values['controller.lambda.0']);
  assert.equal(point.ensemble.runs, 3);
  assert.ok(first);
  await page.close();
});

test('a two-axis sweep shows a heat map with one cell per point', async () => {
  const job = await finishedJob(ctx.server.url, example1({
    sweep: { axes: [{ path: 'controller.lambda.0', values: [4, 6, 8] }, { path: 'controller.gamma.1', values: [0.2, 0.4] }] },
  }));
  const page = await newPage(ctx.browser);
  await openView(page, job.id, '#sweep-heat');
  const cells = page.locator('#sweep-heat rect.cell');
  assert.equal(await cells.count(), 6);
  const values = await cells.evaluateAll((els) => els.map((e) => Number(e.dataset.value)));
  const api = job.sweep.points.map((p) => p.statistics.variants.base.output_index.mean);
  assert.deepEqual(values.sort(), [...api].sort());
  // The colour bar: the smallest, middle and largest mean in words, the largest at the top,
  // and the colours of its ends those of the cells with the smallest and largest means.
  const [lo, hi] = [Math.min(...api), Math.max(...api)];
  const ticks = await page.locator('#sweep-heat .colour-bar text.tick').evaluateAll((els) => els.map((e) => ({ v: Number(e.textContent), y: Number(e.getAttribute('y')) })));
  assert.equal(ticks.length, 3);
  ticks.sort((a, b) => a.y - b.y);
  for (const [tick, want] of ticks.map((t, i) => [t.v, [hi, (lo + hi) / 2, lo][i]])) {
    assert.ok(Math.abs(tick - want) <= 5e-3 * Math.abs(want), `tick ${tick} stands for ${want}`);
  }
  const stops = await page.locator('#sweep-heat-scale stop').evaluateAll((els) => els.map((e) => [Number(e.getAttribute('offset')), e.getAttribute('stop-color')]));
  const fillOf = (v) => cells.evaluateAll((els, v) => els.find((e) => Number(e.dataset.value) === v).getAttribute('fill'), v);
  assert.equal(await fillOf(lo), stops.find(([o]) => o === 0)[1], 'the bottom of the bar is the smallest mean');
  assert.equal(await fillOf(hi), stops.find(([o]) => o === 1)[1], 'the top of the bar is the largest mean');
  assert.notEqual(stops[0][1], stops.at(-1)[1]);
  assert.match(await page.locator('#sweep-heat .colour-bar').textContent(), /mean output index/);
  await screenshot(page, 'sweep-heat-map');
  await page.close();
});

test('a tuning run shows the best feasible objective so far against the evaluations', async () => {
  const job = await finishedJob(ctx.server.url, example1({
    ensemble: { runs: 2, seed: 4 },
    tune: { parameters: [{ path: 'controller.lambda.0', lo: 2, hi: 12, scale: 'log' }], minimize: 'output_index', budget: 5 },
  }));
  assert.equal(job.status, 'completed');
  const page = await newPage(ctx.browser);
  await openView(page, job.id, '#tune-progress');
  const chart = await chartOf(page, '#tune-progress');
  const objectives = chart.series.feasible.map((y, i) => y ?? chart.series.infeasible[i]);
  assert.deepEqual(objectives, job.tune.evaluations.map((e) => e.objective));
  // The best feasible objective so far, computed here from the API's evaluations.
  let best = null;
  const want = job.tune.evaluations.map((e) => { if (e.feasible && e.objective != null && (best == null || e.objective < best)) best = e.objective; return best; });
  assert.deepEqual(chart.series['best feasible so far'], want);
  for (const [axis, ticks] of chart.ticks.entries()) assert.ok(ticks.filter(Boolean).length >= 4, `tune axis ${axis}: ${ticks}`);
  // Ended: a full bar, and the reason, as the API's evaluations and budget say.
  const n = job.tune.evaluations.length;
  const why = n >= 5 ? /budget reached: 5 of 5 evaluations/ : new RegExp(`stopped early after ${n} of 5 evaluations: the search had converged`);
  assert.match(await page.innerText('#study-end'), why);
  assert.match(await page.innerText('#status-line'), why);
  assert.equal(await page.evaluate(() => document.querySelector('#progress-fill').style.width), '100%');
  await screenshot(page, 'tune-progress');
  await page.close();
});

test('the study views fit a 390 px phone and grow in projector mode', async () => {
  const job = await finishedJob(ctx.server.url, example1({
    ensemble: { runs: 2, seed: 2 },
    sweep: { axes: [{ path: 'controller.lambda.0', lo: 3, hi: 12, points: 3 }] },
  }));
  const phone = await newPage(ctx.browser, { width: 390, height: 844 });
  await openView(phone, job.id, '#sweep-pareto');
  for (const sel of ['#sweep-line', '#sweep-pareto']) {
    const c = await chartOf(phone, sel);
    assert.ok(c.width <= 390, `${sel} is ${c.width} px wide on a 390 px screen`);
    assert.match(c.xlabel, /^(controller\.lambda\.0$|Control effort .*, mean$)/);
    assert.doesNotMatch(c.xlabel, /log scale/, 'a linear axis is not labelled as log');
  }
  assert.ok(await phone.evaluate(() => document.documentElement.scrollWidth <= 390), 'nothing overflows sideways');
  await screenshot(phone, 'sweep-phone');
  const desk = await newPage(ctx.browser, { width: 1280, height: 720 });
  await openView(desk, job.id, '#sweep-pareto');
  const before = await chartOf(desk, '#sweep-pareto');
  await desk.check('#big');
  await desk.waitForFunction((h) => document.querySelector('#sweep-pareto')?.uplot.height > h, before.height);
  const after = await chartOf(desk, '#sweep-pareto');
  assert.ok(after.height > before.height, `${before.height} -> ${after.height}`);
  assert.ok(await desk.evaluate(() => parseFloat(document.querySelector('#sweep-pareto').uplot.axes[0].font[0]) >= 17), 'projector fonts');
  await desk.uncheck('#big');
  assert.deepEqual(phone.problems, []);
  assert.deepEqual(desk.problems, []);
  await phone.close();
  await desk.close();
});

/** The dashboard on example1 over 1 s, with the study form set to `kind`. */
async function studyForm(page, kind) {
  await openDashboard(page, ctx.server.url);
  await page.waitForFunction(() => window.__backstep.state.presetName === 'example1');
  await page.fill('[data-path="sim.t_end"]', '1');
  await page.selectOption('[data-path="study.kind"]', kind);
  await page.waitForSelector(`#study [data-path="${kind === 'sweep' ? 'sweep.mode' : 'tune.minimize'}"]`);
}

const submitted = (page) => page.waitForFunction(() => /#\/jobs\//.test(location.hash), null, { timeout: 30_000 })
  .then(() => page.evaluate(() => location.hash.split('/').pop()));

test('the sweep form submits the sweep it shows; the view has no empty run plots and passes axe-core', async () => {
  const page = await newPage(ctx.browser);
  await studyForm(page, 'sweep');
  // The field list holds array elements by index and whole arrays, and no refused fields.
  const paths = await page.locator('#study [data-path="sweep.axes[0].path"] option').evaluateAll((os) => os.map((o) => o.value));
  assert.ok(paths.includes('controller.lambda.0') && paths.includes('controller.kb.1') && paths.includes('controller.lambda'), paths.join(' '));
  assert.ok(!paths.some((p) => p.startsWith('ensemble') || p === 'noise.seed'), paths.join(' '));
  await page.selectOption('#study [data-path="sweep.axes[0].path"]', 'controller.gamma.1');
  await page.fill('#study [data-path="sweep.axes[0].lo"]', '20');
  await page.fill('#study [data-path="sweep.axes[0].hi"]', '0.6');
  // lo >= hi: the server's problem shows in the study field, naming the axis.
  await page.waitForSelector('.field-study .field-error .problem[data-path="sweep.axes[0].lo"]', { timeout: 30_000 });
  await page.fill('#study [data-path="sweep.axes[0].lo"]', '0.15');
  await page.fill('#study [data-path="sweep.axes[0].points"]', '3');
  await page.fill('#study [data-path="study.members"]', '2');
  await page.click('#add-axis');
  await page.selectOption('#study [data-path="sweep.axes[1].path"]', 'controller.lambda.0');
  await page.fill('#study [data-path="sweep.axes[1].lo"]', '4');
  await page.fill('#study [data-path="sweep.axes[1].hi"]', '8');
  await page.fill('#study [data-path="sweep.axes[1].points"]', '2');
  await page.selectOption('#study [data-path="sweep.axes[1].scale"]', 'linear');
  assert.match(await page.textContent('#study-size'), /^6 points × 2 members × 1 variant = 12 runs of 1,000 steps/);
  await page.waitForSelector('#validation .ok, #validation .warnings');
  await page.click('#run');
  const id = await submitted(page);
  const { body: job } = await getJSON(`${ctx.server.url}/api/jobs/${id}`);
  assert.deepEqual(job.spec.sweep.axes, [
    { path: 'controller.gamma.1', lo: 0.15, hi: 0.6, points: 3, scale: 'log' },
    { path: 'controller.lambda.0', lo: 4, hi: 8, points: 2, scale: 'linear' },
  ]);
  assert.equal(job.spec.ensemble.runs, 2);
  await page.waitForFunction(() => document.querySelectorAll('#sweep-heat rect.cell').length === 6, null, { timeout: 120_000 });
  assert.equal(await page.locator('#plots .uplot').count(), 0, 'no single-run plots above a sweep');
  assert.equal(await page.locator(`#history-table tr[data-job="${id}"] .badge.design`).textContent(), 'sweep');
  const [csv] = await Promise.all([page.waitForEvent('download'), page.click('#design-csv')]);
  const lines = fs.readFileSync(await csv.path(), 'utf8').trim().split('\n');
  assert.equal(lines.length, 1 + 6);
  assert.match(lines[0], /^point,controller\.gamma\.1,controller\.lambda\.0,variant,runs,output_index,/);
  assert.deepEqual(await axeProblems(page), []);
  await screenshot(page, 'sweep-form-and-heat-map');
  // The one 422 is the validation of lo >= hi above.
  assert.deepEqual(page.problems.filter((p) => !/status of 422/.test(p)), []);
  await page.close();
});

test('a running sweep is a sweep in the history, not a convergence study', async () => {
  const job = await submitJob(ctx.server.url, { preset: 'example1', overrides: { ...SLOW_RUN, sweep: { axes: [{ path: 'controller.lambda.0', values: [4, 8] }] } } });
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.server.url);
  const row = page.locator(`#history-table tr[data-job="${job.id}"]`);
  await row.locator('.badge.design').waitFor({ timeout: 30_000 });
  assert.equal(await row.locator('.badge.conv').count(), 0);
  assert.equal(await row.locator('.badge.design').textContent(), 'sweep');
  await getJSON(`${ctx.server.url}/api/jobs/${job.id}`, { method: 'DELETE' });
  await page.close();
});

test('the tuning form submits a tuning run and shows its progress', async () => {
  const page = await newPage(ctx.browser);
  await studyForm(page, 'tune');
  await page.selectOption('#study [data-path="tune.parameters[0].path"]', 'controller.lambda.0');
  await page.fill('#study [data-path="tune.parameters[0].lo"]', '2');
  await page.fill('#study [data-path="tune.parameters[0].hi"]', '12');
  await page.fill('#study [data-path="tune.budget"]', '4');
  await page.selectOption('#study [data-path="tune.subject_to[0].metric"]', 'control_effort_index');
  await page.selectOption('#study [data-path="tune.subject_to[0].side"]', 'max');
  await page.fill('#study [data-path="tune.subject_to[0].max"]', '900');
  await page.waitForSelector('#validation .ok, #validation .warnings');
  await page.click('#run');
  const id = await submitted(page);
  const { body: job } = await getJSON(`${ctx.server.url}/api/jobs/${id}`);
  assert.deepEqual(job.spec.tune.parameters, [{ path: 'controller.lambda.0', lo: 2, hi: 12, scale: 'log' }]);
  assert.deepEqual(job.spec.tune.subject_to, [{ metric: 'control_effort_index', max: 900 }]);
  assert.equal(job.spec.tune.budget, 4);
  await page.waitForFunction(() => document.querySelector('#tune-progress')?.uplot && document.querySelector('#study-end'), null, { timeout: 120_000 });
  assert.equal(await page.locator('#plots .uplot').count(), 0);
  assert.deepEqual(await axeProblems(page), []);
  await screenshot(page, 'tune-form-and-progress');
  await page.close();
});
