// A fresh install: the server binary started from an empty folder (no static/, no
// node_modules/ beside it) serves a dashboard that loads uPlot and draws a run's plots,
// from the files embedded in the binary.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { suite, newPage, openDashboard, waitFinal } from './helpers.mjs';

const empty = fs.mkdtempSync(path.join(os.tmpdir(), 'backstep-fresh-'));
const ctx = suite({ cwd: empty }, { teardown: () => fs.rmSync(empty, { recursive: true, force: true }) });

test('from an empty folder the dashboard loads uPlot and draws every plot of a run', async () => {
  assert.deepEqual(fs.readdirSync(empty), [], 'nothing beside the server');
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.server.url);
  assert.equal(await page.evaluate(() => typeof window.uPlot), 'function', 'uPlot is loaded');
  await page.selectOption('#preset', 'example1');
  await page.waitForFunction(() => window.__backstep.state.presetName === 'example1' && window.__backstep.state.spec);
  await page.click('#run');
  await page.waitForFunction(() => /^#\/jobs\//.test(location.hash));
  await waitFinal(page);
  const samples = await page.evaluate(() => window.__backstep.state.run.summary.samples);
  await page.waitForFunction((n) => window.__backstep.state.run.samples === n, samples);
  await page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));
  const stats = await page.evaluate(() => window.__backstep.stats());
  assert.deepEqual(stats.map((s) => s.plot), ['y', 'z1', 'x', 'theta', 'u', 'phase', 'loop']);
  for (const plot of stats) {
    for (const chart of plot.charts) {
      for (const series of chart) assert.equal(series.points, samples, `${plot.plot} / ${series.label}`);
    }
  }
  assert.ok(await page.locator('.plot-card canvas').count() >= 5, 'the plots have canvases');
  assert.deepEqual(page.problems, []);
});
