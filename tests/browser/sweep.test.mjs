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

test('a running tune shows its evaluations and the best so far live, from its stream', async () => {
  // Two parameters, a budget of 8, two members of 10 s at dt = 1e-5: an evaluation takes a
  // while, so the page sees the tune part-way.
  const job = await submitJob(ctx.server.url, { preset: 'example1', overrides: {
    sim: { t_end: 10, dt: 0.00001, control_dt: 0.00001 }, ensemble: { runs: 2, seed: 5 },
    tune: { parameters: [{ path: 'controller.lambda.0', lo: 2, hi: 12, scale: 'log' }, { path: 'controller.gamma.1', lo: 0.1, hi: 0.8, scale: 'log' }], minimize: 'output_index', budget: 8 },
  } });
  const page = await newPage(ctx.browser);
  await openDashboard(page, `${ctx.server.url}/#/jobs/${job.id}`);
  // Before the job ends: the best-so-far line has points, the table rows, and the bar says
  // "k of 8 evaluations", all at one moment (the end before that fails the test).
  const first = await (await page.waitForFunction(() => {
    const card = document.querySelector('#tune-progress');
    const final = !!window.__backstep.state.run?.final;
    const best = card?.uplot ? Array.from(card.uplot.data[3]).filter((v) => v != null).length : 0;
    const rows = document.querySelectorAll('#tune-evaluations tbody tr').length;
    const bar = document.querySelector('#evaluations')?.textContent || '';
    const fill = Number(document.querySelector('#progress').getAttribute('aria-valuenow'));
    return final || (best >= 1 && bar === ` · ${rows} of 8 evaluations`) ? { final, best, rows, bar, fill } : null;
  }, null, { timeout: 120_000 })).jsonValue();
  assert.ok(!first.final && first.best >= 1 && first.rows >= 1, `the best so far is drawn before the end: ${JSON.stringify(first)}`);
  assert.ok(first.fill > 0 && first.fill < 100, `the bar part-way: ${first.fill}`);
  // More evaluations arrive while it runs (or it ends), each frame adding rows.
  await page.waitForFunction((k) => document.querySelectorAll('#tune-evaluations tbody tr').length > k || window.__backstep.state.run.final, first.rows, { timeout: 120_000 });
  await page.waitForFunction(() => window.__backstep.state.run.final && document.querySelector('#study-end'), null, { timeout: 180_000 });
  const { body: done } = await getJSON(`${ctx.server.url}/api/jobs/${job.id}`);
  assert.equal(await page.locator('#tune-evaluations tbody tr').count(), done.tune.evaluations.length);
  const chart = await chartOf(page, '#tune-progress');
  let best = null;
  assert.deepEqual(chart.series['best feasible so far'], done.tune.evaluations.map((e) => { if (e.feasible && e.objective != null && (best == null || e.objective < best)) best = e.objective; return best; }));
  await page.close();
});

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

test('a two-axis sweep shows a heat map with one cell per point, drawn by uPlot', async () => {
  const job = await finishedJob(ctx.server.url, example1({
    sweep: { axes: [{ path: 'controller.lambda.0', lo: 3, hi: 12, points: 3, scale: 'log' }, { path: 'controller.gamma.1', values: [0.2, 0.4] }] },
  }));
  const page = await newPage(ctx.browser);
  await openView(page, job.id, '#sweep-heat');
  const heat = await page.evaluate(() => {
    const card = document.querySelector('#sweep-heat');
    const u = card.uplot;
    return { cells: card.cells.map(({ index, x, y, value, fill }) => ({ index, x, y, value, fill })), xdistr: u.scales.x.distr, ydistr: u.scales.y.distr,
      labels: u.axes.map((a) => a.label), ticks: u.axes.map((a) => (a._values || []).map(String)), canvas: !!card.querySelector('canvas') };
  });
  // One cell per point at the API's axis values, with the API's mean.
  assert.equal(heat.cells.length, 6);
  assert.ok(heat.canvas, 'painted on the chart canvas');
  for (const p of job.sweep.points) {
    const c = heat.cells.find((q) => q.index === p.index);
    assert.equal(c.x, p.values['controller.lambda.0']);
    assert.equal(c.y, p.values['controller.gamma.1']);
    assert.equal(c.value, p.statistics.variants.base.output_index.mean);
  }
  // uPlot's axes: the log axis spaced and labelled as log, the linear one as linear, at
  // least four labelled ticks each.
  assert.equal(heat.xdistr, 3);
  assert.equal(heat.ydistr, 1);
  assert.match(heat.labels[0], /controller\.lambda\.0 \(log scale\)/);
  assert.doesNotMatch(heat.labels[1], /log/);
  for (const [axis, ticks] of heat.ticks.entries()) assert.ok(ticks.filter(Boolean).length >= 4, `axis ${axis}: ${ticks}`);
  // The colour bar: five ticks from the smallest mean (bottom) to the largest (top), and the
  // colours of its ends those of the cells with the smallest and largest means.
  const api = job.sweep.points.map((p) => p.statistics.variants.base.output_index.mean);
  const [lo, hi] = [Math.min(...api), Math.max(...api)];
  const ticks = await page.locator('#sweep-heat .colour-bar text.tick').evaluateAll((els) => els.map((e) => ({ v: Number(e.textContent), y: Number(e.getAttribute('y')) })));
  assert.equal(ticks.length, 5);
  ticks.sort((a, b) => b.y - a.y);
  ticks.forEach((t, i) => {
    const want = lo + (i / 4) * (hi - lo);
    assert.ok(Math.abs(t.v - want) <= 5e-3 * Math.abs(want), `tick ${t.v} stands for ${want}`);
  });
  const stops = await page.locator('#sweep-heat-scale stop').evaluateAll((els) => els.map((e) => [Number(e.getAttribute('offset')), e.getAttribute('stop-color')]));
  const fillOf = (v) => heat.cells.find((c) => c.value === v).fill;
  assert.equal(fillOf(lo), stops.find(([o]) => o === 0)[1], 'the bottom of the bar is the smallest mean');
  assert.equal(fillOf(hi), stops.find(([o]) => o === 1)[1], 'the top of the bar is the largest mean');
  assert.notEqual(stops[0][1], stops.at(-1)[1]);
  assert.match(await page.locator('#sweep-heat .colour-bar').textContent(), /mean output index/);
  // The cursor names the cell it is on: the middle of point 4's cell.
  const target = job.sweep.points[4];
  const at = await page.evaluate((p) => {
    const card = document.querySelector('#sweep-heat');
    const c = card.cells.find((q) => q.index === p);
    const u = card.uplot;
    const box = u.over.getBoundingClientRect();
    return { x: box.left + u.valToPos(c.x, 'x'), y: box.top + u.valToPos(c.y, 'y') };
  }, target.index);
  await page.locator('#sweep-heat').scrollIntoViewIfNeeded();
  await page.mouse.move(at.x, at.y);
  await page.waitForFunction((i) => document.querySelector('#sweep-heat').dataset.cell === String(i), target.index);
  const readout = await page.innerText('#sweep-heat .heat-readout');
  const four = (v) => String(Number(v.toPrecision(4)));
  assert.ok(readout.includes(`point ${target.index}: controller.lambda.0 = ${four(target.values['controller.lambda.0'])}, controller.gamma.1 = ${four(target.values['controller.gamma.1'])}: mean output index ${four(target.statistics.variants.base.output_index.mean)}`), readout);
  await screenshot(page, 'sweep-heat-map');
  // Projector mode: a taller chart, larger fonts and a larger colour bar.
  const size = () => page.evaluate(() => { const c = document.querySelector('#sweep-heat'); return { height: c.uplot.height, font: parseFloat(c.uplot.axes[0].font[0]), bar: c.querySelector('.colour-bar').getBoundingClientRect().height }; });
  const small = await size();
  await page.check('#big');
  await page.waitForFunction((h) => document.querySelector('#sweep-heat')?.uplot?.height > h, small.height);
  const big = await size();
  assert.ok(big.font >= 17 && big.bar > small.bar, `${JSON.stringify(small)} -> ${JSON.stringify(big)}`);
  await page.uncheck('#big');
  await page.waitForFunction((h) => document.querySelector('#sweep-heat')?.uplot?.height === h, small.height);
  // On a 390 px phone the heat map and its colour bar fit the screen.
  await page.setViewportSize({ width: 390, height: 844 });
  await page.waitForFunction(() => { const c = document.querySelector('#sweep-heat'); return c && Number(c.dataset.width) <= 300; });
  const fit = await page.evaluate(() => ({ page: document.documentElement.scrollWidth, bar: document.querySelector('#sweep-heat .colour-bar').getBoundingClientRect().right }));
  assert.ok(fit.page <= 390 && fit.bar <= 390, JSON.stringify(fit));
  await screenshot(page, 'sweep-heat-map-phone', { fullPage: false });
  await page.close();
});

test('the study charts follow their card when the window is resized', async () => {
  const job = await finishedJob(ctx.server.url, example1({
    ensemble: { runs: 2, seed: 2 },
    sweep: { axes: [{ path: 'controller.lambda.0', values: [4, 6, 8, 10] }] },
  }));
  const page = await newPage(ctx.browser);
  await page.setViewportSize({ width: 1366, height: 768 });
  await openView(page, job.id, '#sweep-line');
  const widths = () => page.evaluate(() => ['#sweep-line', '#sweep-pareto'].map((s) => {
    const card = document.querySelector(s);
    return { canvas: card.querySelector('canvas').getBoundingClientRect().width, body: card.querySelector('.card-body').clientWidth };
  }));
  const wide = await widths();
  await page.setViewportSize({ width: 700, height: 768 });
  // Each chart takes its card's new width (debounced): the canvas follows the card.
  await page.waitForFunction((before) => ['#sweep-line', '#sweep-pareto'].every((s, i) => {
    const card = document.querySelector(s);
    const w = card.querySelector('canvas').getBoundingClientRect().width;
    return w < before[i].canvas - 20 && Math.abs(w - Math.max(260, Math.min(720, card.querySelector('.card-body').clientWidth))) <= 2;
  }), wide);
  const narrow = await widths();
  await page.setViewportSize({ width: 1366, height: 768 });
  await page.waitForFunction((before) => ['#sweep-line', '#sweep-pareto'].every((s, i) => document.querySelector(s).querySelector('canvas').getBoundingClientRect().width > before[i].canvas + 20), narrow);
  for (const [i, w] of (await widths()).entries()) assert.ok(Math.abs(w.canvas - wide[i].canvas) <= 2, `${w.canvas} back to ${wide[i].canvas}`);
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
  await page.waitForFunction(() => document.querySelector('#sweep-heat')?.cells?.length === 6, null, { timeout: 120_000 });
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
