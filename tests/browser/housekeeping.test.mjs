// Housekeeping and lab exercises in the dashboard (SPEC 6.6): the history's delete button
// (with a confirmation) and export links, a lab preset's task text and locked fields, and
// the instructor's view of the workspace's runs by student.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { suite, newPage, getJSON, openDashboard, finishedJob, waitJobFinal } from './helpers.mjs';

const ADMIN = 'browser-admin-token-0123456789';
const presets = fs.mkdtempSync(path.join(os.tmpdir(), 'backstep-presets-'));
fs.writeFileSync(path.join(presets, 'lab1.json'), JSON.stringify({
  title: 'Lab 1: the first gain',
  task: 'Change λ1 until the tracking error settles within 5 s.\nKeep the barrier kb as given.',
  preset: 'example1',
  overrides: { sim: { t_end: 2 } },
  locked: ['controller.kb', 'sim.t_end'],
}));
const ctx = suite({ servers: { open: { args: ['--presets', presets] }, lab: { args: ['--auth'], env: { BACKSTEP_ADMIN_TOKEN: ADMIN } } } },
  { teardown: () => fs.rmSync(presets, { recursive: true, force: true }) });

test('the delete button asks, then deletes the run and its trajectory; the exports are linked', async () => {
  const short = { preset: 'example1', overrides: { sim: { t_end: 1 } } };
  const gone = await finishedJob(ctx.open.url, short);
  const kept = await finishedJob(ctx.open.url, short);
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.open.url);
  const row = `#history-table tr[data-job="${gone.id}"]`;
  await page.waitForSelector(row);
  assert.equal(await page.getAttribute('#export-csv', 'href'), '/api/export/summaries.csv');
  assert.equal(await page.getAttribute('#export-zip', 'href'), '/api/export/jobs.zip');

  // Dismissed: nothing happens.
  page.once('dialog', (dialog) => dialog.dismiss());
  await page.click(`${row} button.del`);
  assert.equal((await getJSON(`${ctx.open.url}/api/jobs/${gone.id}`)).status, 200);
  let asked = '';
  page.once('dialog', (dialog) => { asked = dialog.message(); dialog.accept(); });
  await page.click(`${row} button.del`);
  await page.waitForSelector(row, { state: 'detached' });
  assert.match(asked, /Delete run #.* and its trajectory\?/);
  assert.equal((await getJSON(`${ctx.open.url}/api/jobs/${gone.id}`)).status, 404);
  assert.equal((await getJSON(`${ctx.open.url}/api/jobs/${gone.id}/trajectory`)).status, 404);
  assert.ok(await page.$(`#history-table tr[data-job="${kept.id}"]`), 'the other run stays');
  assert.deepEqual(page.problems, []);
});

test("a lab preset shows its task, disables its locked fields, and runs with the student's change", async () => {
  const page = await newPage(ctx.browser);
  await openDashboard(page, ctx.open.url);
  await page.selectOption('#preset', 'lab1');
  await page.waitForFunction(() => window.__backstep.state.presetName === 'lab1' && !document.querySelector('#exercise')?.hidden);
  assert.equal(await page.textContent('#exercise h3'), 'Lab 1: the first gain');
  assert.match(await page.textContent('#exercise .task'), /Change λ1 until the tracking error settles within 5 s\.\nKeep the barrier/);
  const state = (p) => page.$eval(`#form [data-path="${p}"]`, (el) => el.disabled);
  assert.equal(await state('controller.kb[0]'), true);
  assert.equal(await state('sim.t_end'), true);
  assert.equal(await state('controller.lambda[0]'), false);
  await page.fill('#form [data-path="controller.lambda[0]"]', '7');
  await page.dispatchEvent('#form [data-path="controller.lambda[0]"]', 'change');
  await page.click('#run');
  await page.waitForFunction(() => window.__backstep.state.run?.final, null, { timeout: 120_000 });
  const id = await page.evaluate(() => window.__backstep.state.run.id);
  const job = await waitJobFinal(ctx.open.url, id);
  assert.equal(job.preset, 'lab1');
  assert.equal(job.spec.controller.lambda[0], 7);
  assert.equal(job.spec.sim.t_end, 2);
  // Choosing a built-in preset frees the fields again.
  await page.selectOption('#preset', 'example1');
  await page.waitForFunction(() => document.querySelector('#exercise').hidden);
  assert.equal(await state('controller.kb[0]'), false);
  assert.deepEqual(page.problems, []);
});

test("the instructor's view lists the workspace's runs by student", async () => {
  const auth = (token) => ({ 'content-type': 'application/json', authorization: `Bearer ${token}` });
  const { body: ws } = await getJSON(`${ctx.lab.url}/api/workspaces`, { method: 'POST', headers: auth(ADMIN), body: JSON.stringify({ name: 'lab1', students: 2 }) });
  const runs = { 'student-01': 2, 'student-02': 1 };
  for (const [k, member] of Object.keys(runs).entries()) {
    for (let i = 0; i < runs[member]; i++) {
      const { status, body } = await getJSON(`${ctx.lab.url}/api/jobs`, { method: 'POST', headers: auth(ws.student_tokens[k]), body: JSON.stringify({ preset: 'example1', overrides: { sim: { t_end: 1 } } }) });
      assert.equal(status, 202, JSON.stringify(body));
    }
  }
  const page = await newPage(ctx.browser);
  await openDashboard(page, `${ctx.lab.url}/#token=${ws.instructor_token}`);
  await page.waitForSelector('#by-student section.student');
  const groups = await page.$$eval('#by-student section.student', (sections) => sections.map((s) => [s.dataset.member, s.querySelectorAll('tbody tr').length, s.querySelector('h3').textContent]));
  assert.deepEqual(groups.map(([m, n]) => [m, n]), [['student-01', 2], ['student-02', 1]]);
  assert.match(groups[0][2], /student-01 2 runs/);
  // A student sees a plain history of its own runs.
  const student = await newPage(ctx.browser);
  await openDashboard(student, `${ctx.lab.url}/#token=${ws.student_tokens[1]}`);
  await student.waitForSelector('#history-table tbody tr');
  assert.equal(await student.$('#by-student'), null);
  assert.equal(await student.$$eval('#history-table tbody tr', (r) => r.length), 1);
  assert.deepEqual(page.problems, []);
  assert.deepEqual(student.problems, []);
});
