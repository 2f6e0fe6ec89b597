// Browser tests of the dashboard in headless Chromium against the real server.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import path from 'node:path';
import { suite, setSim, newPage, screenshot, getJSON, openDashboard, waitFinal, waitDrawn, repoRoot, finishedJob, SLOW_RUN } from './helpers.mjs';

const ctx = suite();

/** Deep equality with numbers equal to 1e-12 relative (the stored spec may round the last digit). */
function assertClose(actual, expected, where = '') {
  if (typeof expected === 'number' && typeof actual === 'number') {
    assert.ok(Math.abs(actual - expected) <= 1e-12 * Math.max(1, Math.abs(expected)), `${where}: ${actual} vs ${expected}`);
  } else if (expected && typeof expected === 'object') {
    assert.equal(typeof actual, 'object', where);
    assert.deepEqual(Object.keys(actual).sort(), Object.keys(expected).sort(), where);
    for (const k of Object.keys(expected)) assertClose(actual[k], expected[k], `${where}.${k}`);
  } else assert.deepEqual(actual, expected, where);
}

function allSeriesPoints(stats) {
  return stats.flatMap((p) => p.charts.flatMap((c) => c.map((s) => ({ plot: p.plot, ...s }))));
}

async function runPreset(page, preset) {
  await page.selectOption('#preset', preset);
  await page.waitForFunction((p) => window.__backstep.state.presetName === p && window.__backstep.state.spec, preset);
  await page.click('#run');
  await page.waitForFunction(() => /^#\/jobs\//.test(location.hash));
  await waitFinal(page);
  return page.evaluate(() => window.__backstep.state.run.id);
}

test('the page loads with no console errors and offers the presets', async () => {
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.server.url);
  const { body: presets } = await getJSON(`${ctx.server.url}/api/presets`);
  const options = await page.$$eval('#preset option', (os) => os.map((o) => o.value).filter(Boolean));
  const names = (Array.isArray(presets) ? presets : presets.presets || []).map((p) => (typeof p === 'string' ? p : p.name));
  assert.deepEqual(options.sort(), names.sort());
  // Every section of SPEC 5.1 is in the form, in the spec's order, then the ensemble of 5.5,
  // the convergence study of 6.3 and the sweep or tuning of 6.5.
  const sections = await page.$$eval('#form details.section', (ds) => ds.map((d) => d.dataset.section));
  assert.deepEqual(sections, ['plant', 'reference', 'constraints', 'controller', 'actuator', 'noise', 'sim', 'ensemble', 'convergence', 'study']);
  // Arrays are sized to the plant order (2 for example1).
  for (const p of ['constraints.kc', 'controller.lambda', 'controller.kb', 'sim.x0']) {
    assert.equal(await page.locator(`[data-path^="${p}["]`).count(), 2, p);
  }
  // Help texts and choices are the service's own (GET /api/constants), not copies.
  const { body: constants } = await getJSON(`${ctx.server.url}/api/constants`);
  for (const p of ['sim.dt', 'controller.beta', 'noise.intensity', 'controller.kb', 'sim.control_dt', 'sim.settling_dwell', 'sim.settling_band', 'convergence.levels']) {
    assert.equal(await page.locator(`.field[data-field="${p}"] > .help`).textContent(), constants.fields[p].description, p);
  }
  for (const p of ['sim.scheme', 'noise.channels', 'sim.on_state_violation', 'plant.model']) {
    const options = await page.$$eval(`select[data-path="${p}"] option`, (os) => os.map((o) => o.value));
    assert.deepEqual(options, constants.fields[p].values, p);
  }
  assert.equal(await page.getAttribute('[data-path="sim.dt"]', 'placeholder'), String(constants.fields['sim.dt'].default));
  // The raw JSON view shows the preset's spec.
  const json = JSON.parse(await page.inputValue('#json'));
  const { body: preset } = await getJSON(`${ctx.server.url}/api/presets/example1`);
  assert.deepEqual(json, preset.spec && !preset.plant ? preset.spec : preset);
  await page.waitForSelector('#validation .ok, #validation .warnings');
  await screenshot(page, '01-start');
  assert.deepEqual(page.problems, []);
  await page.context().close();
});

test('running example1 draws all five plots with every streamed point and the API metrics', async () => {
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.server.url);
  const id = await runPreset(page, 'example1');
  const { status, body: job } = await getJSON(`${ctx.server.url}/api/jobs/${id}`);
  assert.equal(status, 200);
  assert.ok(job.summary, 'the job has a summary');
  const samples = job.summary.samples ?? 5001;
  if (job.status === 'completed') assert.equal(samples, 5001);
  await page.waitForFunction((n) => window.__backstep.state.run.samples === n, samples);
  assert.equal(await page.evaluate(() => window.__backstep.state.run.via), 'stream', 'the samples came over the websocket');
  // The board says when each card shows every sample (the phase plane and the loop too).
  await waitDrawn(page, samples);
  const stats = await page.evaluate(() => window.__backstep.stats());
  assert.deepEqual(stats.map((s) => s.plot), ['y', 'z1', 'x', 'theta', 'u', 'phase', 'loop']);
  assert.equal(stats[2].charts.length, 2, 'one state chart per x_i');
  assert.equal(stats[3].charts.length, 2, 'one axis per theta_i');
  const series = allSeriesPoints(stats);
  assert.ok(series.length >= 9, `series: ${series.length}`);
  for (const s of series) assert.equal(s.points, samples, `${s.plot} / ${s.label}`);
  assert.equal(await page.locator('.plot-card canvas').count(), 9);
  assert.equal(await page.locator('.plot-card svg[role="img"]').count(), 2, 'the phase plane and the hysteresis loop');
  assert.equal(stats[1].charts.length, 3, 'z1, then z2, then V');
  assert.match(stats[1].charts[2][0].label, /^V = /);
  // Every metric of the API's summary is in the table with the same value.
  for (const [key, value] of Object.entries(job.summary)) {
    const cell = page.locator(`#summary-table tr[data-metric="${key}"]`);
    assert.equal(await cell.count(), 1, `row for ${key}`);
    assert.deepEqual(JSON.parse(await cell.getAttribute('data-value')), value, key);
  }
  const oi = await page.locator('#summary-table tr[data-metric="output_index"] td').innerText();
  assert.ok(oi.length > 0);
  // Downloads: CSV link points at the API, spec JSON and PNG produce files.
  assert.equal(await page.getAttribute('#run-actions a[download$=".csv"]', 'href'), `/api/jobs/${id}/trajectory?format=csv`);
  const csv = await fetch(`${ctx.server.url}/api/jobs/${id}/trajectory?format=csv`).then((r) => r.text());
  assert.equal(csv.trim().split('\n').length, samples + 1);
  const [specDl] = await Promise.all([page.waitForEvent('download'), page.click('text=⬇ Spec JSON')]);
  const specText = fs.readFileSync(await specDl.path(), 'utf8');
  assertClose(JSON.parse(specText), job.spec, 'spec');
  const [pngDl] = await Promise.all([page.waitForEvent('download'), page.click('.plot-card[data-plot="z1"] button:has-text("PNG")')]);
  assert.match(pngDl.suggestedFilename(), /\.png$/);
  const png = fs.readFileSync(await pngDl.path());
  fs.mkdirSync(path.join(repoRoot, 'tests/browser/output'), { recursive: true });
  await pngDl.saveAs(path.join(repoRoot, 'tests/browser/output/02c-exported-z1.png'));
  assert.equal(png.subarray(1, 4).toString(), 'PNG');
  // History lists the run.
  await page.waitForSelector(`#history-table tr[data-job="${id}"]`);
  await screenshot(page, '02-example1-run');
  await page.locator('.plot-card[data-plot="x"]').screenshot({ path: path.join(repoRoot, 'tests/browser/output/02b-states.png') });
  // Hover read-out: moving over a plot fills the legend with values.
  await page.locator('.plot-card[data-plot="y"]').scrollIntoViewIfNeeded();
  await page.evaluate(() => window.scrollBy(0, -80)); // clear of the sticky header
  const box = await page.locator('.plot-card[data-plot="y"] .u-over').boundingBox();
  await page.mouse.move(box.x + box.width * 0.35, box.y + box.height / 2);
  await page.mouse.move(box.x + box.width * 0.4, box.y + box.height / 2, { steps: 3 });
  await page.waitForFunction(() => [...document.querySelectorAll('.plot-card[data-plot="y"] .u-legend .u-value')].some((v) => /\d/.test(v.textContent)));
  const legend = await page.locator('.plot-card[data-plot="y"] .u-legend .u-value').allInnerTexts();
  assert.ok(legend.some((v) => /\d/.test(v) && v !== '—'), `legend: ${legend}`);
  // Zoom: drag over 20% of the time axis narrows every plot's x range.
  await page.mouse.move(box.x + box.width * 0.2, box.y + box.height / 2);
  await page.mouse.down();
  await page.mouse.move(box.x + box.width * 0.4, box.y + box.height / 2, { steps: 5 });
  await page.mouse.up();
  await page.waitForFunction(() => window.__backstep.board.zoom);
  await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
  const zoom = await page.evaluate(() => window.__backstep.board.zoom);
  assert.ok(zoom && zoom[1] - zoom[0] < 20, `zoom ${zoom}`);
  const ranges = await page.evaluate(() => window.__backstep.board.allCharts().map((c) => c.u.scales.x.max - c.u.scales.x.min));
  for (const r of ranges) assert.ok(Math.abs(r - (zoom[1] - zoom[0])) < 1e-6);
  await screenshot(page, '03-example1-zoomed', { fullPage: false });
  assert.deepEqual(page.problems, []);
  await page.context().close();
});

/** Fill the form with the slow run of helpers.mjs and start it. */
async function startSlowRun(page) {
  await page.waitForFunction(() => window.__backstep.state.presetName === 'example1');
  await setSim(page, SLOW_RUN.sim);
  await page.click('#run');
  await page.waitForFunction(() => { const r = window.__backstep.state.run; return r && r.samples > 0; }, null, { timeout: 60_000 });
}

test('the idle page shows the charts of its plant with their bounds; a run of the same plant again takes the charts on the board, cleared and drawn from its own samples; another order makes new ones', async () => {
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.server.url);
  await page.waitForFunction(() => window.__backstep.state.presetName === 'example1');
  // Before any run: the nine charts of a plant of order 2, empty, with the form's bounds.
  await page.waitForFunction(() => window.__backstep.board.allCharts().length === 9 && !window.__backstep.board.busy());
  const preview = await page.evaluate(() => window.__backstep.board.allCharts().map((c) => ({ u: c.u, samples: c.u.data[0].length, bounds: c.bounds().map((b) => b.v) })));
  assert.ok(preview.every((c) => c.samples === 0), 'no samples before a run');
  assert.deepEqual(preview.find((c) => c.bounds.length === 2 && c.bounds[0] === 2)?.bounds, [2, -2], '±kc₁ = 2 on x₁');
  await page.fill('[data-path="constraints.kc[0]"]', '2.5');
  await page.waitForFunction(() => window.__backstep.board.allCharts().some((c) => c.bounds().some((b) => b.v === 2.5)) && !window.__backstep.board.busy());
  await page.evaluate(() => { window.__preview = window.__backstep.board.allCharts().map((c) => c.u); });
  await page.fill('[data-path="constraints.kc[0]"]', '2');
  await runPreset(page, 'example1');
  await page.waitForFunction(() => !window.__backstep.board.busy());
  await page.evaluate(() => { window.__first = window.__backstep.board.allCharts().map((c) => c.u); });
  assert.ok(await page.evaluate(() => window.__first.every((u, i) => u === window.__preview[i])), 'the first run took the idle page\'s charts');
  const before = await page.evaluate(() => window.__backstep.stats());
  // Another seed: the same columns and plots, other values.
  await page.fill('[data-path="noise.seed"]', '4242');
  await page.waitForFunction(() => window.__backstep.state.spec.noise.seed === 4242);
  const firstId = await page.evaluate(() => window.__backstep.state.run.id);
  await page.click('#run');
  await page.waitForFunction((id) => window.__backstep.state.run?.id && window.__backstep.state.run.id !== id, firstId);
  await waitFinal(page);
  await page.waitForFunction(() => !window.__backstep.board.busy());
  const same = await page.evaluate(() => { const now = window.__backstep.board.allCharts(); return now.length === window.__first.length && now.every((c, i) => c.u === window.__first[i]); });
  assert.ok(same, 'the same uPlot charts drew the second run');
  assert.equal(await page.locator('.plot-card canvas').count(), 9);
  const id = await page.evaluate(() => window.__backstep.state.run.id);
  const { body: tr } = await getJSON(`${ctx.server.url}/api/jobs/${id}/trajectory`);
  const after = await page.evaluate(() => window.__backstep.stats());
  let differ = 0;
  for (const [p, plot] of after.entries()) {
    for (const [k, chart] of plot.charts.entries()) {
      for (const [j, s] of chart.entries()) {
        assert.equal(s.points, tr.columns.t.length, `${plot.plot} ${s.label}: every sample of the second run`);
        assert.equal(s.drawnMin, s.min, `${plot.plot} ${s.label}: its lowest sample is drawn`);
        assert.equal(s.drawnMax, s.max, `${plot.plot} ${s.label}: its highest sample is drawn`);
        if (s.max !== before[p].charts[k][j].max || s.min !== before[p].charts[k][j].min) differ++;
      }
    }
  }
  assert.ok(differ >= 5, `${differ} series show other extremes than the first run's`);
  // Every point drawn on x1's chart is a sample of the second run (the first run's differ).
  const x1 = await page.evaluate(() => { const c = window.__backstep.board.allCharts().find((x) => x.ylabel === 'x₁'); return Array.from(c.u.data[1]); });
  const own = new Set(tr.columns.x1);
  assert.ok(x1.length > 100 && x1.every((v) => own.has(v)), `${x1.filter((v) => !own.has(v)).length} of ${x1.length} drawn points are not the second run's`);
  assert.equal(await page.evaluate(() => document.querySelector('#plots').classList.contains('waiting')), false, 'not dimmed once its stream answered');
  // A custom plant of order 3: other columns (x3, z3, ...), other charts.
  await page.selectOption('[data-path="plant.model"]', 'custom');
  await page.click('button:has-text("+ state")');
  await page.waitForFunction(() => window.__backstep.state.spec.sim.x0.length === 3);
  await page.click('#run');
  await page.waitForFunction((i) => window.__backstep.state.run?.id && window.__backstep.state.run.id !== i, id);
  await waitFinal(page);
  await page.waitForFunction(() => !window.__backstep.board.busy());
  const fresh = await page.evaluate(() => { const now = window.__backstep.board.allCharts(); return { n: now.length, reused: now.filter((c) => window.__first.includes(c.u)).length }; });
  assert.equal(fresh.reused, 0, 'a plant of another order gets charts of its own');
  assert.ok(fresh.n > 9, `${fresh.n} charts for three states`);
  assert.deepEqual(page.problems, []);
  await page.context().close();
});

test('a slow run plots live while it streams, and the form stays usable', async () => {
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.server.url);
  await startSlowRun(page);
  const total = SLOW_RUN.sim.t_end / 0.01 + 1;
  const observe = () => page.evaluate(() => {
    const r = window.__backstep.state.run;
    const pts = window.__backstep.stats()[0].charts[0].map((x) => x.points);
    return { samples: r.samples, final: r.final, pts, width: document.getElementById('progress-fill').style.width };
  });
  // Editing the form while the run streams changes the spec being edited, not the run.
  await page.fill('[data-path="noise.seed"]', '7');
  await page.waitForFunction(() => window.__backstep.state.spec.noise.seed === 7);
  assert.equal((await observe()).final, false, 'the run is still streaming');
  // Watch until the plots and the progress bar have moved through a few states: the page
  // records what it shows each time a card says it has drawn new samples (backstep:drawn)
  // and each time the bar moves, up to the end of the run or 60 s.
  const seen = await page.evaluate((total) => new Promise((resolve) => {
    const seen = [];
    const plots = document.getElementById('plots');
    const fill = document.getElementById('progress-fill');
    const record = () => {
      const r = window.__backstep.state.run;
      if (!r || r.final) { finish(); return; }
      const pts = window.__backstep.stats()[0].charts[0].map((x) => x.points);
      seen.push({ samples: r.samples, final: r.final, pts, width: fill.style.width, status: document.getElementById('status-line').textContent });
      const partial = seen.filter((x) => x.samples > 0 && x.samples < total);
      if (partial.length >= 5 && new Set(partial.map((x) => x.width)).size >= 3) finish();
    };
    const bar = new MutationObserver(record);
    const timer = setTimeout(() => finish(), 60_000);
    function finish() { clearTimeout(timer); bar.disconnect(); plots.removeEventListener('backstep:drawn', record); resolve(seen); }
    plots.addEventListener('backstep:drawn', record);
    bar.observe(fill, { attributes: true });
    record();
  }), total);
  const id = await page.evaluate(() => window.__backstep.state.run.id);
  await getJSON(`${ctx.server.url}/api/jobs/${id}`, { method: 'DELETE' });
  await waitFinal(page);
  const partial = seen.filter((st) => st.samples > 0 && st.samples < total);
  assert.ok(partial.length >= 5, `saw ${partial.length} intermediate states: ${JSON.stringify(seen.map((x) => x.samples))}`);
  // The plots keep up with the stream: what is drawn is what has arrived, never more.
  assert.ok(partial.every((st) => st.pts.every((p) => p <= st.samples)));
  assert.ok(partial.some((st) => st.pts.every((p) => p > 0)), 'the plots draw while the run streams');
  assert.ok(partial.some((st) => st.width !== '0%' && st.width !== '100%'), 'the progress bar moves');
  // The status line speaks of the run, not of the page's drawing.
  assert.ok(partial.every((st) => /t = [\d.]+ \/ 200 s/.test(st.status) && !/redraws/.test(st.status)), partial.at(-1).status);
  const redraws = await page.evaluate(() => window.__backstep.redraws());
  assert.ok(redraws >= 2, `redraws ${redraws}`);
  assert.deepEqual(page.problems, []);
  await page.context().close();
});

test('the previous run of the same plant stays under the new one as a ghost, with a switch', async () => {
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.server.url);
  await page.selectOption('#preset', 'example1');
  await page.waitForFunction(() => window.__backstep.state.presetName === 'example1' && window.__backstep.state.spec);
  await page.fill('[data-path="sim.t_end"]', '4');
  await page.waitForFunction(() => window.__backstep.state.spec.sim.t_end === 4);
  await page.click('#run');
  await page.waitForFunction(() => /^#\/jobs\//.test(location.hash));
  await waitFinal(page);
  const first = await page.evaluate(() => window.__backstep.state.run.id);
  // The first run has nothing under it.
  assert.equal(await page.locator('#ghost-toggle').count(), 0);
  assert.ok((await page.evaluate(() => window.__backstep.ghost())).every((c) => c.id === null && c.drawn === 0));
  await page.fill('[data-path="controller.lambda[0]"]', '12');
  await page.waitForFunction(() => window.__backstep.state.spec.controller.lambda[0] === 12);
  await page.click('#run');
  await page.waitForFunction((id) => { const r = window.__backstep.state.run; return r && r.id !== id; }, first);
  await waitFinal(page);
  const second = await page.evaluate(() => window.__backstep.state.run.id);
  await waitDrawn(page, await page.evaluate(() => window.__backstep.state.run.samples));
  // Every chart of the run's own signals draws the first run under the second.
  const ghosts = await page.evaluate(() => window.__backstep.ghost());
  const of = (plot) => ghosts.filter((g) => g.plot === plot);
  assert.deepEqual(of('y').map((g) => g.cols), [['x1']], 'y only: y_d is the same reference');
  assert.deepEqual(of('z1').map((g) => g.cols), [['z1'], ['z2'], ['V']]);
  assert.deepEqual(of('x').map((g) => g.cols), [['x1'], ['x2']]);
  for (const g of ghosts) {
    assert.equal(g.id, first, `${g.plot} ${g.ylabel}`);
    assert.ok(g.drawn > 0, `${g.plot} ${g.ylabel} draws the ghost`);
  }
  // The ghost is the first run's trajectory: its extremes are the stored run's own, and
  // the y axis takes them in.
  const { body: tr } = await getJSON(`${ctx.server.url}/api/jobs/${first}/trajectory`);
  const ghost = await page.evaluate(() => { const g = window.__backstep.state.run.ghost; return { t: [g.t[0], g.t.at(-1)], ext: g.ext }; });
  assert.deepEqual(ghost.t, [tr.columns.t[0], tr.columns.t.at(-1)]);
  for (const col of ['x1', 'x2', 'z1', 'u']) {
    const ys = tr.columns[col].filter((v) => v != null);
    assert.deepEqual(ghost.ext[col], [Math.min(...ys), Math.max(...ys)], col);
  }
  const yScale = await page.evaluate(() => { const c = window.__backstep.board.cards.find((k) => k.id === 'u').charts[0].u.scales.y; return [c.min, c.max]; });
  assert.ok(yScale[0] <= ghost.ext.u[0] && yScale[1] >= ghost.ext.u[1], `u axis ${yScale} holds the ghost ${ghost.ext.u}`);
  // The switch: labelled, reached with the keyboard, remembered; off draws no ghost.
  const toggle = page.getByLabel(/Previous run #\w+ as a ghost/);
  assert.equal(await toggle.getAttribute('id'), 'ghost-toggle');
  assert.match(await page.textContent('label.ghost-toggle'), new RegExp(`#${first.slice(0, 8)}`));
  assert.equal(await toggle.isChecked(), true);
  await toggle.focus();
  await page.keyboard.press('Space');
  assert.equal(await toggle.isChecked(), false);
  await page.waitForFunction(() => window.__backstep.ghost().every((g) => g.drawn === 0 && g.id === null));
  assert.equal(await page.evaluate(() => localStorage.getItem('backstep.ghost')), '0');
  await page.keyboard.press('Space');
  await page.waitForFunction((id) => window.__backstep.ghost().every((g) => g.drawn > 0 && g.id === id), first);
  await screenshot(page, '02d-ghost');
  // y_d is drawn after y (over it), dark and dashed.
  const series = (await page.evaluate(() => window.__backstep.stats()))[0].charts[0].map((x) => x.label);
  assert.deepEqual(series, ['y = x₁', 'y_d (reference)']);
  // A new page opened on the second run has no earlier run of its own: no ghost.
  const fresh = await newPage(ctx.browser);
  await openDashboard(fresh, `${ctx.server.url}/#/jobs/${second}`);
  await waitFinal(fresh);
  assert.equal(await fresh.locator('#ghost-toggle').count(), 0);
  assert.deepEqual(page.problems, []);
  assert.deepEqual(fresh.problems, []);
  await fresh.context().close();
  await page.context().close();
});

test('a running job can be cancelled from the page', async () => {
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.server.url);
  await startSlowRun(page);
  await page.waitForFunction(() => { const r = window.__backstep.state.run; return r && r.samples > 50 && !r.final; }, null, { timeout: 60_000 });
  await page.click('#run-actions button:has-text("Cancel")');
  await waitFinal(page);
  const st = await page.evaluate(() => ({ status: window.__backstep.state.run.status, samples: window.__backstep.state.run.samples, id: window.__backstep.state.run.id }));
  assert.equal(st.status, 'cancelled');
  assert.ok(st.samples < SLOW_RUN.sim.t_end / 0.01 + 1);
  assert.match(await page.innerText('#banner'), /cancelled/);
  const { body: job } = await getJSON(`${ctx.server.url}/api/jobs/${st.id}`);
  assert.equal(job.status, 'cancelled');
  assert.equal(job.summary.samples, st.samples, 'the page shows every sample the server kept');
  assert.deepEqual(page.problems, []);
  await page.context().close();
});

test('a custom plant sizes every per-state array to its order', async () => {
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.server.url);
  await page.waitForFunction(() => window.__backstep.state.presetName === 'example1');
  await page.selectOption('[data-path="plant.model"]', 'custom');
  assert.equal(await page.locator('[data-path^="plant.drift["]').count(), 2);
  await page.click('button:has-text("+ state")');
  for (const p of ['plant.drift', 'plant.diffusion', 'constraints.kc', 'controller.lambda', 'controller.sigma', 'controller.gamma', 'controller.kb', 'controller.theta0', 'sim.x0']) {
    assert.equal(await page.locator(`[data-path^="${p}["]`).count(), 3, p);
  }
  const spec = JSON.parse(await page.inputValue('#json'));
  assert.equal(spec.controller.networks.length, 3);
  assert.deepEqual(spec.controller.networks[2].inputs, ['x1', 'x2', 'x3', 'theta2']);
  assert.equal(spec.sim.x0.length, 3);
  // Only the last drift uses u (pure-feedback form): the new state links the chain, and the
  // server takes the spec. Another plant is no longer example1: Run sends the whole spec.
  assert.deepEqual(spec.plant.drift.map((d) => /\bu\b/.test(d)), [false, false, true]);
  assert.equal(spec.plant.drift[1], 'x3');
  const checked = await getJSON(`${ctx.server.url}/api/validate`, { method: 'POST', headers: { 'content-type': 'application/json' }, body: JSON.stringify(spec) });
  assert.equal(checked.status, 200, JSON.stringify(checked.body));
  assert.match(await page.textContent('#request-preview'), /full spec/);
  // Editing the raw JSON updates the form.
  spec.controller.kb[2] = 2.5;
  await page.click('#rawjson summary');
  await page.fill('#json', JSON.stringify(spec, null, 2));
  await page.waitForFunction(() => document.querySelector('[data-path="controller.kb[2]"]').value === '2.5');
  await page.click('button:has-text("− state")');
  assert.equal(await page.locator('[data-path^="controller.kb["]').count(), 2);
  const two = JSON.parse(await page.inputValue('#json'));
  assert.equal((await getJSON(`${ctx.server.url}/api/validate`, { method: 'POST', headers: { 'content-type': 'application/json' }, body: JSON.stringify(two) })).status, 200);
  await page.click('#run');
  await page.waitForFunction(() => window.__backstep.state.run?.job?.id);
  assert.match(await page.textContent('#run-title'), /^custom #/);
  await page.waitForSelector('#validation .ok, #validation .warnings, #validation .errors');
  await screenshot(page, '11-custom-plant', { fullPage: false });
  assert.deepEqual(page.problems.filter((p) => !/status of 422/.test(p)), []);
  await page.context().close();
});

test('an invalid field shows the server message beside it', async () => {
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.server.url);
  await page.waitForSelector('#validation .ok, #validation .warnings');
  const { status, body } = await getJSON(`${ctx.server.url}/api/validate`, {
    method: 'POST', headers: { 'content-type': 'application/json' },
    body: JSON.stringify({ preset: 'example1', overrides: { controller: { kb: [1.1, -1] } } }),
  });
  assert.equal(status, 422);
  const detail = body.error.details.find((d) => d.path === 'controller.kb[1]');
  assert.ok(detail, `server details: ${JSON.stringify(body.error.details)}`);
  await page.fill('[data-path="controller.kb[1]"]', '-1');
  const field = page.locator('.field[data-field="controller.kb"]');
  await page.waitForSelector('.field[data-field="controller.kb"] .field-error .problem');
  const text = await field.locator('.field-error').innerText();
  assert.ok(text.includes(detail.reason), `beside the field: ${text}; server: ${detail.reason}`);
  assert.ok(await page.locator('[data-path="controller.kb[1]"].invalid').count() === 1);
  assert.match(await page.inputValue('#json'), /-1/);
  // Pressing Run shows the same problem and starts nothing.
  const before = (await getJSON(`${ctx.server.url}/api/jobs`)).body.total;
  await page.click('#run');
  await page.waitForSelector('#validation .errors');
  assert.equal((await getJSON(`${ctx.server.url}/api/jobs`)).body.total, before);
  await field.evaluate((el) => el.scrollIntoView({ block: 'center' }));
  await screenshot(page, '04-invalid-field', { fullPage: false });
  // Fixing it clears the message.
  await page.fill('[data-path="controller.kb[1]"]', '1.74');
  await page.waitForSelector('.field[data-field="controller.kb"] .field-error .problem', { state: 'detached' });
  assert.deepEqual(page.problems.filter((p) => !/status of 422/.test(p)), []);
  await page.context().close();
});

test('a shared run URL reopens that run in a new page', async () => {
  const runs = { example1: (await finishedJob(ctx.server.url, { preset: 'example1' })).id };
  const page = await newPage(ctx.browser);
  await openDashboard(page, `${ctx.server.url}/#/jobs/${runs.example1}`);
  await waitFinal(page);
  const st = await page.evaluate(() => ({ id: window.__backstep.state.run.id, samples: window.__backstep.state.run.samples }));
  assert.equal(st.id, runs.example1);
  assert.equal(await page.evaluate(() => window.__backstep.state.run.via), 'stream', 'a stored run replays over the websocket');
  const { body: job } = await getJSON(`${ctx.server.url}/api/jobs/${runs.example1}`);
  assert.equal(st.samples, job.summary.samples ?? 5001);
  await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
  for (const s of allSeriesPoints(await page.evaluate(() => window.__backstep.stats()))) assert.equal(s.points, st.samples, s.label);
  assert.deepEqual(JSON.parse(await page.getAttribute('#summary-table tr[data-metric="output_index"]', 'data-value')), job.summary.output_index);
  assert.match(await page.innerText('#run-title'), new RegExp(runs.example1.slice(0, 8)));
  // The form shows the run's spec, so it can be tweaked and rerun.
  assert.deepEqual(JSON.parse(await page.inputValue('#json')), job.spec);
  // The ?job= form of the link works too.
  const page2 = await newPage(ctx.browser);
  await openDashboard(page2, `${ctx.server.url}/?job=${runs.example1}`);
  await waitFinal(page2);
  assert.equal(await page2.evaluate(() => window.__backstep.state.run.id), runs.example1);
  await screenshot(page, '05-shared-url');
  assert.deepEqual(page.problems, []);
  assert.deepEqual(page2.problems, []);
  await page.context().close();
  await page2.context().close();
});

test('two runs overlay on the same plots with metrics side by side', async () => {
  const runs = { example1: (await finishedJob(ctx.server.url, { preset: 'example1' })).id };
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.server.url);
  await page.waitForFunction(() => window.__backstep.state.presetName === 'example1');
  // The asymptotic baseline: beta = 1.
  await page.click('.field[data-field="controller.beta"] button:has-text("baseline")');
  await page.waitForFunction(() => window.__backstep.state.spec.controller.beta === 1);
  await page.click('#run');
  await page.waitForFunction((prev) => { const r = window.__backstep.state.run; return r && r.id !== prev && r.final; }, runs.example1, { timeout: 120_000 });
  const baseline = await page.evaluate(() => window.__backstep.state.run.id);
  const { body: jb } = await getJSON(`${ctx.server.url}/api/jobs/${baseline}`);
  assert.equal(jb.spec.controller.beta, 1);
  // Select both in the history and overlay them.
  await page.waitForSelector(`#history-table tr[data-job="${runs.example1}"]`);
  for (const id of [runs.example1, baseline]) {
    const cb = page.locator(`#history-table tr[data-job="${id}"] input[type=checkbox]`);
    if (!(await cb.isChecked())) await cb.check();
  }
  await page.click('#compare-btn');
  await page.waitForFunction(() => window.__backstep.state.compare && window.__backstep.state.compare.length === 2);
  // Charts are made one a frame: wait until the z1 chart holds both runs.
  await page.waitForFunction(() => {
    const z1 = window.__backstep.stats()[1];
    return z1 && z1.charts[0] && z1.charts[0].length === 2;
  });
  const stats = await page.evaluate(() => window.__backstep.stats());
  assert.deepEqual(stats.map((s) => s.plot), ['y', 'z1', 'x', 'theta', 'u', 'phase', 'loop', 'diff']);
  const z1 = stats[1].charts[0];
  assert.equal(z1.length, 2, 'z1 of both runs');
  assert.match(z1[0].label, /z₁/);
  const { body: ja } = await getJSON(`${ctx.server.url}/api/jobs/${runs.example1}`);
  for (const s of z1) assert.ok(s.points === ja.summary.samples || s.points === jb.summary.samples, `${s.label}: ${s.points}`);
  const heads = await page.$$eval('#compare-table thead th.run-col', (ths) => ths.length);
  assert.equal(heads, 2);
  const cells = await page.$$eval('#compare-table tr[data-metric="output_index"] td[data-value]', (tds) => tds.map((td) => JSON.parse(td.dataset.value)));
  const byId = await page.evaluate(() => window.__backstep.state.compare.map((r) => r.id));
  const expect = { [runs.example1]: ja.summary.output_index, [baseline]: jb.summary.output_index };
  assert.deepEqual(cells, byId.map((id) => expect[id]));
  assert.match(await page.innerText('#compare-table'), /controller\.beta/);
  await screenshot(page, '06-overlay');
  // The comparison has its own URL.
  const url = page.url();
  const page2 = await newPage(ctx.browser);
  await openDashboard(page2, url);
  await page2.waitForFunction(() => window.__backstep.state.compare && window.__backstep.state.compare.length === 2);
  assert.deepEqual(page.problems, []);
  assert.deepEqual(page2.problems, []);
  await page.context().close();
  await page2.context().close();
});

test('a run that crosses its barrier shows the early-end banner and a marker on every plot', async () => {
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.server.url);
  await page.waitForFunction(() => window.__backstep.state.presetName === 'example1');
  // Noise intensity 1 (the model as printed) drives z2 across its barrier for most seeds (SPEC 4.4).
  let job = null;
  for (const seed of [4, 2, 3, 5]) {
    await page.fill('[data-path="noise.intensity"]', '1');
    await page.fill('[data-path="noise.seed"]', String(seed));
    await page.waitForFunction((sd) => window.__backstep.state.spec.noise.seed === sd, seed);
    const prev = await page.evaluate(() => window.__backstep.state.run && window.__backstep.state.run.id);
    await page.click('#run');
    await page.waitForFunction((p) => { const r = window.__backstep.state.run; return r && r.id !== p && r.final && r.summary; }, prev, { timeout: 120_000 });
    const id = await page.evaluate(() => window.__backstep.state.run.id);
    job = (await getJSON(`${ctx.server.url}/api/jobs/${id}`)).body;
    if (job.summary && job.summary.ended_at) break;
  }
  assert.ok(job.summary.ended_at, 'one of the seeds ends early');
  const e = job.summary.ended_at;
  await page.waitForSelector('#banner:not([hidden])');
  const banner = await page.innerText('#banner');
  assert.match(banner, /ended early/i);
  assert.match(banner, new RegExp(e.reason.replace('_', ' ')));
  await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
  const marks = await page.evaluate(() => window.__backstep.board.allCharts().map((c) => c.vmarks().filter((m) => m.kind === 'early').map((m) => m.t)));
  for (const m of marks) assert.deepEqual(m, [e.time]);
  const samples = await page.evaluate(() => window.__backstep.state.run.samples);
  assert.equal(samples, job.summary.samples);
  for (const s of allSeriesPoints(await page.evaluate(() => window.__backstep.stats()))) assert.equal(s.points, samples, s.label);
  await screenshot(page, '10-early-end');
  await page.locator('.plot-card[data-plot="z1"]').screenshot({ path: path.join(repoRoot, 'tests/browser/output/10b-early-end-errors.png') });
  assert.deepEqual(page.problems, []);
  await page.context().close();
});

test('example2 and the projector view render readably', async () => {
  const page = await newPage(ctx.browser, { width: 1280, height: 800 });
  await openDashboard(page, ctx.server.url);
  const id = await runPreset(page, 'example2');
  assert.ok(id);
  await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
  await screenshot(page, '07-example2-laptop');
  await page.check('#big');
  await page.waitForFunction(() => document.body.classList.contains('big'));
  await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
  await screenshot(page, '08-example2-projector', { fullPage: false });
  const stats = await page.evaluate(() => window.__backstep.stats());
  assert.equal(stats.length, 7);
  await page.uncheck('#big');
  assert.deepEqual(page.problems, []);
  await page.context().close();
});

test('the printed example is rejected with the numbers shown beside the field', async () => {
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.server.url);
  const { body: presets } = await getJSON(`${ctx.server.url}/api/presets`);
  assert.ok(presets.presets.some((p) => p.name === 'example1-printed'), 'the printed preset is served');
  await page.selectOption('#preset', 'example1-printed');
  await page.waitForSelector('#validation .errors');
  const n = await page.locator('#form .field.has-error, #form .subhead.has-error').count();
  const general = await page.locator('#validation .errors.general').count();
  assert.ok(n + general >= 1);
  await screenshot(page, '09-printed-rejected', { fullPage: false });
  await page.context().close();
});

// 199,300 since a large run streams with fewer and shorter long tasks: frames read in slices
// of ~4 ms (stream.js), columns filled in place in Float64Arrays with room for the whole run,
// one chart made or drawn a frame whoever asks, uPlot warmed up while the page is idle
// (plots.js), the end of a run in tasks of their own (run.js): 3.5 KB more.
// 195,483 since the end of a large run renders only what changed (history rows kept, charts
// drawn from the same samples left alone, plots off screen not painted) and the sweep heat
// map's colour bar (sweep.js): 2,983 bytes more.
// 192,500 since housekeeping and the lab (SPEC 6.6): the delete button, the export links,
// a lab exercise's task and locked fields, and the instructor's runs by student: 4.8 KB,
// 191.6 KB in all.
// 187,000 since the sweep and tuning forms (study.js), the sweep and tuning CSVs, the
// kinds of listed jobs, and drawing a frame at a time while a large run streams: 18.1 KB,
// 186.9 KB in all.
// 175,000 since the sweep, Pareto and tuning views (SPEC 6.5, sweep.js) and the workspace
// sign-in (SPEC 6.6, auth.js) came in: 15 KB between them, 164 KB in all.
// 150,000 since the dashboard works on every screen and for large runs: binary frames with
// reconnect and resume (stream.js, net.js), min/max decimation (decimate.js), cursors, fit,
// XY cards, the run difference and SVG/PNG export (plots.js, cards.js, svg.js), failure
// explanations, notes and plain type errors. 112,000 since the convergence view (SPEC 6.3)
// and the diagnostics of 6.4; before, 100,000.
// 203,000 until the lab (SPEC 6.6): its instructor page (labpage.js, about 11 KB, loaded
// only when #/lab is opened, so a student's page does not fetch it), the goal and change
// words (lab.js, 3 KB) and their styles added 19 KB.
// 222,000 until issue 22's rest (13 KB): the ghost of the previous run (plots.js, run.js,
// 4 KB), the study views drawn with uPlot (studyplot.js and its callers, 5.5 KB, the SVG
// axes they replace removed), the page that survives a restart and plain sign-in (api.js,
// app.js, auth.js, stream.js, 2.5 KB). 236,000 until the form offered the baselines of
// issue 23 (form.js: the law, barrier, adaptation and PID fields, 0.4 KB) and the #/lab form
// chose the exercises a workspace offers (labpage.js, 0.14 KB). 236,600 until issue 24's
// point 7 and issue 22's study views (13.3 KB): names that say what they hold (`element`
// for `h`, `state`, `constants`: 2.6 KB over 400 call sites), the documented store
// (state.js, 1.4 KB) and the modules that replaced the hooks (compare.js, preview.js, 0.8 KB
// of headers and imports), the heat map drawn by uPlot with its colour bar, cursor readout
// and the tuning table (sweep.js, 3.2 KB), charts that follow their card (studyplot.js,
// 1.6 KB), a tune's progress from its stream (stream.js, run.js, 1.2 KB).
test("the page's own JS and CSS stay under 250 KB (250,000 bytes)", () => {
  const dir = path.join(repoRoot, 'static');
  let total = 0;
  const walk = (d) => {
    for (const e of fs.readdirSync(d, { withFileTypes: true })) {
      const p = path.join(d, e.name);
      // static/vendor/ holds uPlot's distribution files, not the page's own code.
      if (e.isDirectory()) { if (p !== path.join(dir, 'vendor')) walk(p); }
      else if (/\.(m?js|css)$/.test(e.name)) total += fs.statSync(p).size;
    }
  };
  walk(dir);
  assert.ok(total < 250_000, `static JS+CSS is ${total} bytes`);
});

test('a run that ended early shows — for its indices in the history, and why it ended', async () => {
  const job = await finishedJob(ctx.server.url, { preset: 'example1', overrides: { sim: { t_end: 1 }, controller: { kb: [0.01, 1.74] } } });
  assert.equal(job.status, 'barrier_crossed');
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.server.url);
  const row = page.locator(`#history-table tr[data-job="${job.id}"]`);
  const cells = await row.locator('td').allTextContents();
  // output idx, effort idx, settling: no number that could read as the best result.
  assert.deepEqual(cells.slice(5, 8), ['—', '—', '—']);
  assert.match(cells[8], /barrier crossed @ /);
  assert.match(await row.locator('td').nth(5).getAttribute('title'), /ended early at t = .*only that part/);
  await page.context().close();
});

test('while a run streams the plots off screen wait, and catch up once scrolled into view', async () => {
  const page = await newPage(ctx.browser, { width: 1440, height: 900 });
  await openDashboard(page, ctx.server.url);
  await page.waitForFunction(() => window.__backstep.state.presetName === 'example1');
  await setSim(page, SLOW_RUN.sim);
  await page.click('#run');
  await page.waitForFunction(() => { const r = window.__backstep.state.run; return r && r.samples > 200 && !window.__backstep.board.busy(); }, null, { timeout: 60_000 });
  // The last drawn time of each chart, and whether it is on screen.
  const charts = () => page.evaluate(() => window.__backstep.board.allCharts().map((c) => ({ t: c.u.data[0].at(-1), visible: c.visible })));
  await page.waitForFunction(() => window.__backstep.board.allCharts().some((c) => !c.visible));
  const t0 = await page.evaluate(() => window.__backstep.state.run.cols.t.at(-1));
  await page.evaluate(() => document.querySelector('.plot-card[data-plot="u"]').scrollIntoView());
  // Within a few frames the plot now on screen shows at least what had arrived before.
  await page.waitForFunction((t) => {
    const c = window.__backstep.board.cards.find((k) => k.id === 'u').charts[0];
    return c.visible && c.u.data[0].at(-1) >= t;
  }, t0, { timeout: 10_000 }).catch(async (e) => {
    const dump = await page.evaluate(() => { const B = window.__backstep.board; const r = window.__backstep.state.run; return { final: r.final, t: r.cols.t.at(-1), pending: B.pending, again: B.again, making: B.making, round: B.round, lastMs: B.lastMs, lastAt: B.lastAt, now: performance.now(), zoom: B.zoom, charts: B.allCharts().map((c) => [c.visible, c.stale, c.u.data[0].at(-1)]) }; });
    throw new Error(`${e.message}: ${JSON.stringify(dump)} t0 ${t0}`);
  });
  const now = await charts();
  assert.ok(now.some((c) => c.visible), JSON.stringify(now));
  const id = await page.evaluate(() => window.__backstep.state.run.id);
  await getJSON(`${ctx.server.url}/api/jobs/${id}`, { method: 'DELETE' });
  assert.deepEqual(page.problems, []);
  await page.context().close();
});
