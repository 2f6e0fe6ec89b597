// Browser tests of sweeps and tuning (SPEC 6.5): a finished sweep's view (its points table,
// the line with bands for one axis, the heat map for two, the Pareto plot whose points
// match the API's fronts) and a click on a point opening that point's runs; a tuning run's
// progress plot of the best so far.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { startServer, launchBrowser, newPage, screenshot, getJSON, openDashboard, finishedJob } from './helpers.mjs';

let server;
let browser;

before(async () => {
  server = await startServer();
  browser = await launchBrowser();
});

after(async () => {
  if (browser) await browser.close();
  if (server) await server.stop();
});

const example1 = (overrides) => ({ preset: 'example1', overrides: { sim: { t_end: 1.0 }, ...overrides } });

async function openView(page, id, selector) {
  await openDashboard(page, server.url);
  await page.evaluate((id) => { location.hash = `#/jobs/${id}`; }, id);
  await page.waitForSelector(selector, { timeout: 60_000 });
}

test('a one-axis sweep shows its points, bands and fronts; a point opens its runs', async () => {
  const job = await finishedJob(server.url, example1({
    ensemble: { runs: 3, seed: 2 },
    compare: [{ name: 'beta1', overrides: { controller: { beta: 1 } } }],
    sweep: { axes: [{ path: 'controller.lambda.0', lo: 3, hi: 12, points: 4, scale: 'log' }] },
  }));
  assert.equal(job.status, 'completed');
  const page = await newPage(browser);
  await openView(page, job.id, '#sweep-points');
  assert.equal(await page.locator('#sweep-points tbody tr').count(), 4 * 2);
  // One band and one mean line per variant.
  assert.equal(await page.locator('#sweep-line polygon.band').count(), 2);
  assert.equal(await page.locator('#sweep-line polyline.mean').count(), 2);
  // The filled points of the Pareto plot are the API's fronts.
  for (const v of ['base', 'beta1']) {
    const shown = await page.locator(`#sweep-pareto circle.on-front[data-variant="${v}"]`).evaluateAll((els) => els.map((e) => Number(e.dataset.index)).sort());
    assert.deepEqual(shown, [...job.sweep.pareto[v]].sort());
  }
  const first = job.sweep.points[0];
  const shownMean = await page.locator('#sweep-points tbody tr[data-index="0"][data-variant="base"] td[data-k="output_index"]').textContent();
  assert.ok(shownMean.length > 0);
  await screenshot(page, 'sweep-one-axis');
  // A click on a point submits its spec as an ensemble job and opens it: the same numbers.
  const index = job.sweep.pareto.base[0];
  await page.locator(`#sweep-pareto circle[data-variant="base"][data-index="${index}"]`).dispatchEvent("click");
  await page.waitForFunction((old) => /#\/jobs\//.test(location.hash) && !location.hash.includes(old), job.id, { timeout: 30_000 });
  const opened = await page.evaluate(() => location.hash.split('/').pop());
  const { body: point } = await getJSON(`${server.url}/api/jobs/${opened}`);
  assert.equal(point.spec.sweep, undefined);
  assert.equal(point.spec.controller.lambda[0], job.sweep.points[index].values['controller.lambda.0']);
  assert.equal(point.ensemble.runs, 3);
  assert.ok(first);
  await page.close();
});

test('a two-axis sweep shows a heat map with one cell per point', async () => {
  const job = await finishedJob(server.url, example1({
    sweep: { axes: [{ path: 'controller.lambda.0', values: [4, 6, 8] }, { path: 'controller.gamma.1', values: [0.2, 0.4] }] },
  }));
  const page = await newPage(browser);
  await openView(page, job.id, '#sweep-heat');
  const cells = page.locator('#sweep-heat rect.cell');
  assert.equal(await cells.count(), 6);
  const values = await cells.evaluateAll((els) => els.map((e) => Number(e.dataset.value)));
  const api = job.sweep.points.map((p) => p.statistics.variants.base.output_index.mean);
  assert.deepEqual(values.sort(), [...api].sort());
  await screenshot(page, 'sweep-heat-map');
  await page.close();
});

test('a tuning run shows the best feasible objective so far against the evaluations', async () => {
  const job = await finishedJob(server.url, example1({
    ensemble: { runs: 2, seed: 4 },
    tune: { parameters: [{ path: 'controller.lambda.0', lo: 2, hi: 12, scale: 'log' }], minimize: 'output_index', budget: 5 },
  }));
  assert.equal(job.status, 'completed');
  const page = await newPage(browser);
  await openView(page, job.id, '#tune-progress');
  assert.equal(await page.locator('#tune-progress circle.evaluation').count(), job.tune.evaluations.length);
  assert.equal(await page.locator('#tune-progress polyline.best').count(), 1);
  await screenshot(page, 'tune-progress');
  await page.close();
});
