// A 200,001-sample run (the service's per-run limit): the samples come in binary frames, the
// plots draw at most two points per pixel column with the true extremes, and zooming in
// draws every sample of the range. Timings (long tasks, typing) are printed by
// tests/browser/bench/dashboard.mjs, not asserted here.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { suite, frames, newPage, openDashboard, waitFinal, finishedJob, getJSON } from './helpers.mjs';

const ctx = suite();

export const LARGE = { preset: 'example1', overrides: { sim: { t_end: 200, sample_dt: 0.001 } } };
test('a 200,001-sample run streams in binary, draws decimated with its true extremes, and in full on zoom', async () => {
  const job = await finishedJob(ctx.server.url, LARGE);
  assert.equal(job.summary.samples, 200_001);
  const page = await newPage(ctx.browser, { width: 1440, height: 900 });
  const kinds = { binary: 0, text: 0, samplesText: 0 };
  page.on('websocket', (ws) => ws.on('framereceived', (f) => {
    if (typeof f.payload === 'string') { kinds.text++; if (f.payload.startsWith('{"type":"samples"')) kinds.samplesText++; } else kinds.binary++;
  }));
  await openDashboard(page, `${ctx.server.url}/#/jobs/${job.id}`);
  await waitFinal(page, 180_000);
  await frames(page);
  assert.equal(await page.evaluate(() => window.__backstep.state.run.samples), 200_001);
  assert.equal(kinds.samplesText, 0, 'no JSON samples frames');
  assert.ok(kinds.binary >= 200, `${kinds.binary} binary frames of at most 1000 samples`);
  const full = await page.evaluate(() => window.__backstep.stats());
  for (const p of full) {
    for (const c of p.charts) {
      for (const s of c) {
        assert.equal(s.points, 200_001, `${p.plot} ${s.label}: every sample stands behind the plot`);
        assert.ok(s.drawn <= 2 * s.width + 2, `${p.plot} ${s.label}: ${s.drawn} points drawn on ${s.width} px`);
        assert.equal(s.drawnMin, s.min, `${p.plot} ${s.label}: the lowest sample is drawn`);
        assert.equal(s.drawnMax, s.max, `${p.plot} ${s.label}: the highest sample is drawn`);
      }
    }
  }
  // Zoom to half a second: 501 samples, every one of them drawn (and one either side).
  await page.evaluate(() => window.__backstep.board.allCharts()[0].u.setScale('x', { min: 100, max: 100.5 }));
  await page.waitForFunction(() => window.__backstep.board.zoom);
  await frames(page);
  const zoomed = await page.evaluate(() => window.__backstep.stats());
  for (const p of zoomed) {
    for (const c of p.charts) {
      for (const s of c) {
        assert.ok(s.points >= 501 && s.points <= 503, `${p.plot} ${s.label}: ${s.points}`);
        assert.equal(s.drawn, s.points, `${p.plot} ${s.label}: full resolution on zoom`);
      }
    }
  }
  const t = await page.evaluate(() => window.__backstep.board.allCharts()[2].u.data[0]);
  // Consecutive samples, 1 ms apart, from before 100 s to past 100.5 s.
  assert.ok(t[0] < 100 + 1e-9 && t.at(-1) > 100.5 - 1e-9, `${t[0]} … ${t.at(-1)}`);
  for (let k = 1; k < t.length; k++) assert.ok(Math.abs(t[k] - t[k - 1] - 0.001) < 1e-9, `t[${k}]`);
  assert.deepEqual(page.problems, []);
  await page.context().close();
});

test('the plots keep their place while a large run streams: from its first chart to its final frame no card grows or shrinks', async () => {
  // Opened at the job's address, the page makes its charts while the run streams in.
  const { body: job } = await getJSON(`${ctx.server.url}/api/jobs`, { method: 'POST', headers: { 'content-type': 'application/json' }, body: JSON.stringify(LARGE) });
  const page = await newPage(ctx.browser, { width: 1440, height: 900 });
  // In every animation frame from the first chart made: the height of the plots and how
  // many charts there are. A chart that changed its height as it was made or drawn would
  // move every card below it, and have the page laid out and painted again.
  await page.addInitScript(() => {
    const seen = (window.__seen = []);
    const tick = () => {
      const run = window.__backstep?.state?.run;
      const made = run ? window.__backstep.board.allCharts().length : 0;
      if (made && !run.final) seen.push({ h: document.querySelector('#plots').getBoundingClientRect().height, made, samples: run.samples });
      if (!run?.final) requestAnimationFrame(tick);
    };
    requestAnimationFrame(tick);
  });
  await openDashboard(page, `${ctx.server.url}/#/jobs/${job.id}`);
  await waitFinal(page, 180_000);
  const seen = await page.evaluate(() => window.__seen);
  const charts = await page.evaluate(() => window.__backstep.board.allCharts().length);
  assert.ok(seen.length >= 10, `${seen.length} frames while it streamed`);
  assert.ok(seen.some((x) => x.made < charts), `charts were made while it streamed (${charts} in all)`);
  assert.ok(seen.at(-1).samples > seen[0].samples, 'samples arrived and were drawn meanwhile');
  const heights = [...new Set(seen.map((x) => x.h))];
  assert.deepEqual(heights, [seen[0].h], `the plots' height changed: ${heights.join(', ')} px`);
  assert.deepEqual(page.problems, []);
  await page.context().close();
});
