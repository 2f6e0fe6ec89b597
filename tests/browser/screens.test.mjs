// Every view on every screen (issue: phones to 4K, projectors): axe-core finds no critical or
// serious violation, nothing overlaps or overflows sideways, and the screenshots at 390x844,
// 1280x720 and 1920x1080 land in tests/browser/output/ for review.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { suite, frames, newPage, screenshot, openDashboard, finishedJob, waitFinal, axeProblems } from './helpers.mjs';

const jobs = {};

const ctx = suite({}, { setup: async () => {
  const short = { sim: { t_end: 5 } };
  jobs.run = (await finishedJob(ctx.server.url, { preset: 'example1' })).id;
  jobs.baseline = (await finishedJob(ctx.server.url, { preset: 'example1', overrides: { controller: { beta: 1 } } })).id;
  // kb1 = 0.01 makes alpha1 so large that z2 crosses its barrier within a few steps.
  jobs.early = (await finishedJob(ctx.server.url, { preset: 'example1', overrides: { controller: { kb: [0.01, 1.74] } } })).id;
  jobs.ensemble = (await finishedJob(ctx.server.url, { preset: 'example1', overrides: { ...short, ensemble: { runs: 6, seed: 7 }, compare: [{ name: 'beta_1', overrides: { controller: { beta: 1 } } }] } })).id;
  jobs.conv = (await finishedJob(ctx.server.url, { preset: 'example1', overrides: { ...short, convergence: { levels: 3 } } })).id;
} });

/** Open a view by its URL and wait until it has drawn. */
async function openView(page, view) {
  const hash = { idle: '', run: `#/jobs/${jobs.run}`, early: `#/jobs/${jobs.early}`, ensemble: `#/jobs/${jobs.ensemble}`,
    conv: `#/jobs/${jobs.conv}`, compare: `#/compare/${jobs.run},${jobs.baseline}` }[view];
  await openDashboard(page, `${ctx.server.url}/${hash}`);
  if (view === 'compare') await page.waitForFunction(() => window.__backstep.state.compare?.length === 2);
  else if (view === 'conv') await page.waitForSelector('#conv-levels');
  else if (view === 'ensemble') await page.waitForSelector('#stats-table');
  else if (view !== 'idle') await waitFinal(page);
  await page.waitForSelector('#validation .ok, #validation .warnings, #validation .errors');
  await frames(page);
}

/** Boxes of the main regions that must not overlap, and sideways overflow, at the current scroll. */
function layoutProblems(page) {
  return page.evaluate(() => {
    const out = [];
    const de = document.documentElement;
    if (de.scrollWidth > innerWidth + 1) out.push(`page is ${de.scrollWidth} px wide in a ${innerWidth} px window`);
    const top = document.querySelector('.top');
    if (top.scrollWidth > top.clientWidth + 1) out.push(`header content is ${top.scrollWidth} px in ${top.clientWidth} px`);
    const box = (el) => el.getBoundingClientRect();
    const meet = (a, b) => a.left < b.right - 1 && b.left < a.right - 1 && a.top < b.bottom - 1 && b.top < a.bottom - 1;
    const cfg = document.querySelector('.config');
    const regions = [...document.querySelectorAll('.view > .card, .view > .banner:not([hidden]), .plots > .card')];
    for (const el of regions) {
      if (cfg.offsetParent && meet(box(cfg), box(el))) out.push(`the configuration overlaps ${el.id || el.dataset.plot || el.className}`);
      if (meet(box(top), box(el)) && getComputedStyle(top).position !== 'sticky') out.push(`the header overlaps ${el.id || el.className}`);
    }
    // The header's own items side by side, never on top of one another.
    const items = [...top.querySelectorAll('h1, nav > *')].map(box);
    items.forEach((a, i) => items.slice(i + 1).forEach((b) => { if (meet(a, b)) out.push('header items overlap'); }));
    for (const el of document.querySelectorAll('.card-head, .runbar-top, .actions')) if (el.scrollWidth > el.clientWidth + 1) out.push(`${el.className} overflows`);
    return out;
  });
}

const SIZES = [[390, 844], [1280, 720], [1920, 1080]];
const VIEWS = ['idle', 'run', 'early', 'compare', 'ensemble', 'conv'];

for (const [width, height] of SIZES) {
  test(`every view at ${width}x${height}: no axe violation, nothing overlaps or overflows`, async () => {
    const page = await newPage(ctx.browser, { width, height });
    for (const view of VIEWS) {
      await openView(page, view);
      assert.deepEqual(await axeProblems(page), [], `${view} at ${width}x${height}`);
      // Overlap at the top, in the middle and at the bottom of the page (sticky parts move).
      for (const at of [0, 0.5, 1]) {
        await page.evaluate((f) => window.scrollTo(0, f * (document.documentElement.scrollHeight - innerHeight)), at);
        assert.deepEqual(await layoutProblems(page), [], `${view} at ${width}x${height}, scrolled ${at * 100}%`);
      }
      await screenshot(page, `screen-${width}x${height}-${view}`);
    }
    // The projector view passes too, and header buttons keep their contrast under the mouse.
    await page.check('#big');
    await frames(page);
    await page.hover('#cfg-toggle');
    assert.deepEqual(await axeProblems(page), [], `projector at ${width}x${height}`);
    assert.deepEqual(await layoutProblems(page), [], `projector at ${width}x${height}`);
    await screenshot(page, `screen-${width}x${height}-projector`);
    await page.uncheck('#big');
    assert.deepEqual(page.problems, []);
    await page.context().close();
  });
}

test('from 360 px to 4K the page never overflows sideways, and the form and plots never overlap', async () => {
  const page = await newPage(ctx.browser, { width: 360, height: 740 });
  await openView(page, 'run');
  for (const [w, h] of [[360, 740], [600, 900], [900, 1000], [1000, 800], [1440, 900], [2560, 1440], [3840, 2160]]) {
    await page.setViewportSize({ width: w, height: h });
    await frames(page);
    for (const at of [0, 0.3, 0.7, 1]) {
      await page.evaluate((f) => window.scrollTo(0, f * (document.documentElement.scrollHeight - innerHeight)), at);
      assert.deepEqual(await layoutProblems(page), [], `${w}x${h} scrolled ${at * 100}%`);
    }
    // Every chart fits its card, once the charts have followed the resize (one a frame).
    const wider = () => [...document.querySelectorAll('.plot-card')]
      .filter((c) => [...c.querySelectorAll('canvas')].some((cv) => cv.getBoundingClientRect().right > c.getBoundingClientRect().right + 1))
      .map((c) => c.dataset.plot);
    await page.waitForFunction(`(${wider})().length === 0`, null, { timeout: 10_000 }).catch(() => {});
    const over = await page.evaluate(`(${wider})()`);
    assert.deepEqual(over, [], `${w}x${h}: charts wider than their card`);
  }
  await page.context().close();
});

test('on a phone, Run brings the plots into view', async () => {
  const page = await newPage(ctx.browser, { width: 390, height: 844 });
  await openView(page, 'idle');
  await page.locator('#run').scrollIntoViewIfNeeded();
  await page.click('#run');
  await waitFinal(page);
  await frames(page);
  const seen = await page.evaluate(() => {
    const r = document.querySelector('#runbar').getBoundingClientRect();
    const p = document.querySelector('.plot-card').getBoundingClientRect();
    return { runbar: r.top >= -1 && r.top < innerHeight, plot: p.top < innerHeight && p.bottom > 0 };
  });
  assert.deepEqual(seen, { runbar: true, plot: true });
  await screenshot(page, 'screen-390x844-after-run', { fullPage: false });
  await page.context().close();
});

test('projector mode scales every text by at least 1.4 and fits two plots at 1280x720', async () => {
  const page = await newPage(ctx.browser, { width: 1280, height: 720 });
  await openView(page, 'run');
  // Font sizes of text the audience reads: the body, headings, legends, buttons, tables.
  const sizes = () => page.evaluate(() => Object.fromEntries(['#status-line', '.card-head h3', '.u-legend .u-label', '#run', '#summary-table td', '.flabel', '.help']
    .map((sel) => [sel, parseFloat(getComputedStyle(document.querySelector(sel)).fontSize)])));
  const chartFonts = () => page.evaluate(() => window.__backstep.board.allCharts().map((c) => c.u.axes[0].font[2]));
  const lines = () => page.evaluate(() => window.__backstep.board.allCharts().map((c) => c.u.series[1].width));
  const [small, smallFont, smallLine] = [await sizes(), await chartFonts(), await lines()];
  await page.check('#big');
  await frames(page);
  const [big, bigFont, bigLine] = [await sizes(), await chartFonts(), await lines()];
  for (const k of Object.keys(small)) assert.ok(big[k] >= 1.4 * small[k] - 0.01, `${k}: ${small[k]} px → ${big[k]} px`);
  bigFont.forEach((f, i) => assert.ok(f >= 1.4 * smallFont[i], `axis font ${smallFont[i]} → ${f}`));
  bigLine.forEach((w, i) => assert.ok(w >= 1.4 * smallLine[i] - 1e-9, `line ${smallLine[i]} → ${w}`));
  // Two charts (y and z1) on screen at once, below the header.
  await page.evaluate(() => {
    const card = document.querySelector('.plot-card[data-plot="y"]');
    window.scrollTo(0, card.getBoundingClientRect().top + scrollY - document.querySelector('.top').offsetHeight - 4);
  });
  const fit = await page.evaluate(() => {
    const head = document.querySelector('.top').getBoundingClientRect().bottom;
    return [...document.querySelectorAll('.plot-card canvas')].filter((c) => { const b = c.getBoundingClientRect(); return b.top >= head - 1 && b.bottom <= innerHeight + 1; }).length;
  });
  assert.ok(fit >= 2, `${fit} charts fit on a 1280x720 projector`);
  await screenshot(page, 'screen-1280x720-projector-plots', { fullPage: false });
  await page.uncheck('#big');
  await page.context().close();
});
