// What a control student expects of a scope and a data inspector, and failures explained:
// cursors with Δt and Δy, y fit per plot, the settling band, XY plots, the difference of two
// runs, named runs, SVG and high-resolution PNG, type errors in plain words, a failure with
// one sample, and the convergence study's CSV.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import { suite, frames, newPage, screenshot, getJSON, openDashboard, waitFinal, finishedJob } from './helpers.mjs';

const ctx = suite();

const five = (v) => Number(v.toPrecision(5));
const num = (s) => Number(s.replace('−', '-'));

async function openRun(page, id) {
  await openDashboard(page, `${ctx.server.url}/#/jobs/${id}`);
  await waitFinal(page);
  await frames(page);
}

test('a barrier crossed before the first plotted sample: its one sample, the point and why', async () => {
  // kb1 = 0.01: alpha1 has z1^3 / (2 (kb1^4 - z1^4)) in it and blows up at once.
  const job = await finishedJob(ctx.server.url, { preset: 'example1', overrides: { controller: { kb: [0.01, 1.74] } } });
  const e = job.summary.ended_at;
  assert.equal(e.reason, 'barrier_crossed');
  assert.equal(e.channel, 2);
  assert.equal(job.summary.samples, 1);
  const page = await newPage(ctx.browser);
  await openRun(page, job.id);
  const banner = await page.innerText('#banner');
  assert.doesNotMatch(banner, /\|[xz]\S* = [-−]/, 'an absolute value is never negative');
  assert.match(banner, new RegExp(`\\|z₂\\| = ${five(Math.abs(e.value))}`));
  const why = await page.innerText('#explain');
  assert.match(why, /α₁ reached ≈ [\d.]+ at t = [\d.]+ s/);
  assert.match(why, /z₂ = x₂ − α₁ = -?[\d.]+ left its barrier ±kb₂ = 1\.74/);
  assert.match(why, /small kb₁ \(here 0\.01\)/);
  // alpha1 = x2 − z2: with |x2| tiny, about −z2.
  assert.ok(Math.abs(num(why.match(/α₁ reached ≈ ([\d.−-]+)/)[1]) + e.value) < 0.01 * Math.abs(e.value));
  // Every series shows its one sample; the time axis ends just past the crossing.
  const stats = await page.evaluate(() => window.__backstep.stats());
  for (const p of stats) for (const c of p.charts) for (const s of c) assert.equal(s.drawn, 1, `${p.plot} ${s.label}`);
  const view = await page.evaluate(() => {
    const charts = window.__backstep.board.allCharts();
    const z2 = charts.find((c) => c.ylabel === 'z₂');
    return { xmax: charts[0].u.scales.x.max, marks: z2.pmarks(), ymin: z2.u.scales.y.min, ymax: z2.u.scales.y.max };
  });
  assert.ok(view.xmax >= e.time && view.xmax < 10 * e.time, `x axis to ${view.xmax}`);
  assert.deepEqual(view.marks.map((m) => [m.t, m.v]), [[e.time, e.value]]);
  assert.ok(view.ymin <= e.value && e.value <= view.ymax, 'the failure point is inside the z₂ plot');
  await screenshot(page, 'inspect-1-one-sample-failure');
  assert.deepEqual(page.problems, []);
  await page.context().close();
});

test('two cursors read t, y and their differences; Fit y; the settling band on z1', async () => {
  const job = await finishedJob(ctx.server.url, { preset: 'example1' });
  const { body: tr } = await getJSON(`${ctx.server.url}/api/jobs/${job.id}/trajectory`);
  const page = await newPage(ctx.browser, { width: 1440, height: 1000 });
  await openRun(page, job.id);
  const over = page.locator('.plot-card[data-plot="y"] .u-over');
  await over.scrollIntoViewIfNeeded();
  const box = await over.boundingBox();
  await page.mouse.click(box.x + box.width * 0.25, box.y + box.height / 2);
  await page.keyboard.down('Shift');
  await page.mouse.click(box.x + box.width * 0.7, box.y + box.height / 2);
  await page.keyboard.up('Shift');
  const { a, b } = await page.evaluate(() => window.__backstep.board.cursors);
  const ia = tr.columns.t.indexOf(a);
  const ib = tr.columns.t.indexOf(b);
  assert.ok(ia > 0 && ib > ia, `cursors on samples: ${a}, ${b}`);
  const text = await page.innerText('.plot-card[data-plot="y"] .readout');
  assert.match(text, new RegExp(`Δt = ${five(b - a)} s`));
  const m = text.match(/y = x₁: (\S+) → (\S+), Δy = (\S+)/);
  assert.ok(m, text);
  const [ya, yb] = [tr.columns.x1[ia], tr.columns.x1[ib]];
  assert.deepEqual([num(m[1]), num(m[2]), num(m[3])], [five(ya), five(yb), five(yb - ya)]);
  // The other plots show the same cursors (u is off screen, so not rendered: its text, not innerText).
  assert.match(await page.textContent('.plot-card[data-plot="u"] .readout'), /u \(after fault \+ hysteresis\): /);
  // z1 on the ±kb1 scale, with the settling band; Fit y fits it to z1 alone.
  const kb1 = job.spec.controller.kb[0];
  const band = job.spec.sim.settling_band ?? (await getJSON(`${ctx.server.url}/api/constants`)).body.fields['sim.settling_band'].default;
  const z1 = () => page.evaluate(() => { const c = window.__backstep.board.cards[1].charts[0]; return { max: c.u.scales.y.max, bounds: c.bounds().map((x) => [x.v, x.label]), marks: c.vmarks().map((x) => [x.kind, x.t]) }; });
  const before = await z1();
  assert.ok(before.max >= kb1);
  assert.ok(before.bounds.some(([v, l]) => v === band && /settling band/.test(l)), JSON.stringify(before.bounds));
  if (job.summary.settling_time != null) assert.ok(before.marks.some(([k, t]) => k === 'settle' && t === job.summary.settling_time));
  await page.click('.plot-card[data-plot="z1"] button:has-text("Fit y")');
  await frames(page);
  const zmax = Math.max(...job.summary.max_abs_z.slice(0, 1));
  const after = await z1();
  assert.ok(after.max < kb1 && after.max >= zmax * 0.99, `fitted to ${after.max} (max |z1| ${zmax}, kb1 ${kb1})`);
  assert.equal(await page.getAttribute('.plot-card[data-plot="z1"] button:has-text("Fit y")', 'aria-pressed'), 'true');
  await screenshot(page, 'inspect-2-cursors-fit');
  // SVG and a PNG at three times the screen size.
  const [svgDl] = await Promise.all([page.waitForEvent('download'), page.click('.plot-card[data-plot="z1"] button:has-text("SVG")')]);
  const svg = fs.readFileSync(await svgDl.path(), 'utf8');
  assert.match(svgDl.suggestedFilename(), /\.svg$/);
  assert.match(svg, /^<svg xmlns="http:\/\/www.w3.org\/2000\/svg"/);
  assert.equal((svg.match(/<path /g) || []).length, 3, 'z1, z2 and V: three charts of one line each');
  const [pngDl] = await Promise.all([page.waitForEvent('download'), page.click('.plot-card[data-plot="z1"] button:has-text("PNG")')]);
  const png = fs.readFileSync(await pngDl.path());
  assert.equal(png.subarray(1, 4).toString(), 'PNG');
  assert.equal(png.readUInt32BE(16), 2700, 'PNG width: 3 x 900');
  assert.deepEqual(page.problems, []);
  await page.context().close();
});

test('the phase plane and the hysteresis loop draw every run; two runs show their difference', async () => {
  const a = await finishedJob(ctx.server.url, { preset: 'example1' });
  const b = await finishedJob(ctx.server.url, { preset: 'example1', overrides: { controller: { beta: 1 } } });
  const page = await newPage(ctx.browser);
  await openRun(page, a.id);
  for (const id of ['phase', 'loop']) {
    // Plots off screen are drawn once they come into view (plots.js): bring each there.
    await page.locator(`.plot-card[data-plot="${id}"]`).scrollIntoViewIfNeeded();
    const svg = page.locator(`.plot-card[data-plot="${id}"] svg[role="img"]`);
    assert.match(await svg.getAttribute('aria-label'), /against/);
    const d = await svg.locator('path').first().getAttribute('d');
    assert.ok(d.split('L').length > 1000, `${id}: a line through the samples`);
  }
  await openDashboard(page, `${ctx.server.url}/#/compare/${a.id},${b.id}`);
  await page.waitForFunction(() => window.__backstep.state.compare?.length === 2);
  await page.locator('.plot-card[data-plot="phase"]').scrollIntoViewIfNeeded();
  await frames(page);
  await page.waitForFunction(() => document.querySelectorAll('.plot-card[data-plot="phase"] svg path').length === 2, null, { timeout: 10_000 }).catch(() => {});
  assert.equal(await page.locator('.plot-card[data-plot="phase"] svg path').count(), 2);
  const [ta, tb] = await Promise.all([a.id, b.id].map(async (id) => (await getJSON(`${ctx.server.url}/api/jobs/${id}/trajectory`)).body.columns));
  const diff = await page.evaluate(() => window.__backstep.board.cards.find((c) => c.id === 'diff').charts.map((c) => c.series[0].src.y));
  // Same sample times: b − a sample by sample.
  for (const k of [0, 100, 2500, 5000]) {
    assert.ok(Math.abs(diff[0][k] - (tb.z1[k] - ta.z1[k])) < 1e-12, `Δz1[${k}]`);
    assert.ok(Math.abs(diff[1][k] - (tb.u[k] - ta.u[k])) < 1e-9 * Math.max(1, Math.abs(tb.u[k])), `Δu[${k}]`);
  }
  await screenshot(page, 'inspect-3-difference');
  assert.deepEqual(page.problems, []);
  await page.context().close();
});

test('a run keeps its name and notes; type errors are all listed in plain words', async () => {
  const job = await finishedJob(ctx.server.url, { preset: 'example1' });
  const page = await newPage(ctx.browser);
  await openRun(page, job.id);
  await page.click('#run-notes summary');
  await page.fill('#run-name', 'kb halved');
  await page.fill('#run-note', 'z1 stays inside; u peaks at the fault');
  await page.reload();
  await page.waitForFunction(() => window.__backstep?.ready);
  await waitFinal(page);
  assert.match(await page.innerText('#run-title'), /“kb halved”/);
  assert.equal(await page.inputValue('#run-note'), 'z1 stays inside; u peaks at the fault');
  await page.waitForSelector(`#history-table tr[data-job="${job.id}"] .run-name`);
  // Two type errors: the server names the first, the page lists both, in words.
  await page.fill('[data-path="controller.kb[0]"]', 'abc');
  await page.fill('[data-path="sim.dt"]', 'x');
  await page.waitForFunction(() => document.querySelectorAll('#validation .errors li').length >= 2);
  const list = await page.innerText('#validation .errors');
  assert.match(list, /controller\.kb\[0\]\s+must be a number, not the text "abc"/);
  assert.match(list, /sim\.dt\s+must be a number, not the text "x"/);
  assert.doesNotMatch(list, /invalid type|f64|expected/);
  await screenshot(page, 'inspect-4-type-errors', { fullPage: false });
  await page.context().close();
});

test("a convergence study's levels table downloads as CSV with the API's numbers", async () => {
  const job = await finishedJob(ctx.server.url, { preset: 'example1', overrides: { sim: { t_end: 5 }, convergence: { levels: 3 } } });
  const page = await newPage(ctx.browser);
  await openDashboard(page, `${ctx.server.url}/#/jobs/${job.id}`);
  await page.waitForSelector('#conv-levels');
  const [dl] = await Promise.all([page.waitForEvent('download'), page.click('button:has-text("Levels CSV")')]);
  const rows = fs.readFileSync(await dl.path(), 'utf8').trim().split('\n').map((l) => l.split(','));
  const c = job.convergence;
  assert.equal(rows.length, c.levels.length + 1);
  const head = rows[0];
  c.levels.forEach((l, i) => {
    assert.equal(Number(rows[i + 1][head.indexOf('dt')]), l.dt);
    assert.equal(Number(rows[i + 1][head.indexOf('steps')]), l.steps);
    for (const [k, v] of Object.entries(l.metrics)) assert.equal(Number(rows[i + 1][head.indexOf(k)]), v, k);
  });
  await page.context().close();
});
