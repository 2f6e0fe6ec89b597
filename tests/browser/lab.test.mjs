// The lab in the browser (SPEC 6.6, docs/LAB.md): the admin creates a workspace on #/lab and
// downloads the join links; a student opens one, sees the exercise's goal, runs it and sees
// the server's grade and what the run changed; the class table shows who passed and
// refreshes; a token is revoked; an instructor's token opens its own class; the workspace
// is deleted.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import fs from 'node:fs';
import { suite, newPage, waitFinal, asToken, getJSON, waitJobFinal, signIn, axeProblems } from './helpers.mjs';

const ADMIN = 'browser-lab-admin-token-0123456789';
const ctx = suite({ args: ['--auth', '--presets', 'presets'], env: { BACKSTEP_ADMIN_TOKEN: ADMIN } });
const admin = asToken(ADMIN);

/** The run on screen (an ensemble here) has ended and the page has drawn it. */
const ended = (page) => page.waitForFunction(() => { const r = window.__backstep.state.run; return r && r.final && !window.__backstep.board.busy(); }, null, { timeout: 120_000 });

function parseCsv(text) {
  return text.trim().split(/\r?\n/).map((line) => line.split(',').map((x) => x.replace(/^"|"$/g, '').replace(/""/g, '"')));
}

test('an admin creates a class on #/lab, a student passes the goal, the class table shows it', async () => {
  const { server, browser } = ctx;
  const solution = JSON.parse(fs.readFileSync(new URL('../../presets/lab1.json', import.meta.url))).solution;
  const page = await newPage(browser, { width: 1366, height: 768 });
  page.on('dialog', (d) => d.accept());
  await signIn(page, server.url, ADMIN);
  await page.waitForSelector('#lab-link:not([hidden])');
  await page.click('#lab-link');
  const lab = page.locator('#lab-view');
  await lab.getByLabel('Name', { exact: true }).fill('physics-101');
  await lab.getByLabel('Students', { exact: true }).fill('3');
  await lab.getByRole('button', { name: 'Create workspace' }).click();
  await page.waitForSelector('#class-table tbody tr[data-member="student-03"]');
  const rows = await page.$$eval('#class-table tbody tr', (trs) => trs.map((tr) => tr.dataset.member));
  assert.deepEqual(rows, ['student-01', 'student-02', 'student-03'], 'every student, none started');
  assert.match(await page.textContent('#class-table tr[data-member="student-01"]'), /not started/);
  // The instructor's page, signed in as the admin: no serious or critical axe-core problem.
  assert.deepEqual(await axeProblems(page), [], 'axe-core on #/lab');

  // The join links as CSV: one row per member with its token and link.
  const [dl] = await Promise.all([page.waitForEvent('download'), page.getByRole('button', { name: 'Download join links (CSV)' }).click()]);
  const sheet = parseCsv(fs.readFileSync(await dl.path(), 'utf8'));
  assert.deepEqual(sheet[0], ['member', 'token', 'join_link']);
  assert.deepEqual(sheet.slice(1).map((r) => r[0]), ['instructor', 'student-01', 'student-02', 'student-03']);
  for (const [, token, link] of sheet.slice(1)) assert.equal(link, `${server.url}/#token=${encodeURIComponent(token)}`);
  const tokens = Object.fromEntries(sheet.slice(1).map((r) => [r[0], r[1]]));

  // A student opens the link: the exercise's goal is beside its task.
  const student = await newPage(browser, { width: 1366, height: 768 });
  await student.goto(sheet[2][2]); // student-01's join link
  await student.waitForFunction(() => window.__backstep?.ready === true, null, { timeout: 30_000 });
  await student.selectOption('#preset', 'lab1');
  await student.waitForSelector('#exercise-goal');
  assert.match(await student.textContent('#exercise-goal'), /mean output_index < 1\.5/);
  // As given, the goal is not met: the badge says so, with each check's value.
  await student.click('#run');
  await student.waitForFunction(() => /^#\/jobs\//.test(location.hash));
  await ended(student);
  await student.waitForSelector('#grade.failed');
  assert.match(await student.textContent('#grade'), /Goal not met/);
  assert.equal(await student.locator('#grade li').count(), 3);
  // The solution (sent as a job with its overrides) passes, and its title names the change.
  const { body: job } = await asToken(tokens['student-01'])(`${server.url}/api/jobs`, { method: 'POST', body: JSON.stringify({ preset: 'lab1', overrides: solution }) });
  await student.goto(`${server.url}/#/jobs/${job.id}`);
  await ended(student);
  await student.waitForSelector('#grade.passed');
  assert.match(await student.textContent('#grade'), /Goal passed/);
  assert.match(await student.textContent('#run-title'), /λ₁ = 12/);
  assert.deepEqual(student.problems, []);

  // The class table refreshes by itself: student-01 has passed, with its best run.
  await page.waitForSelector('#class-table tr[data-member="student-01"] td[data-exercise="lab1"][data-passed="true"]', { timeout: 30_000 });
  assert.match(await page.textContent('#class-table tr[data-member="student-01"]'), new RegExp(`best #${job.id.slice(0, 8)}`));
  assert.match(await page.textContent('#class-table tr[data-member="student-02"]'), /not started/);

  // Revoke student-02's token: the old one stops, the new link is shown.
  await page.click('#class-table tr[data-member="student-02"] button.revoke');
  await page.waitForSelector('.new-token[data-member="student-02"]');
  assert.equal((await asToken(tokens['student-02'])(`${server.url}/api/jobs`)).status, 401);
  const fresh = /#token=(.+)$/.exec(await page.textContent('.new-token[data-member="student-02"] code'))[1];
  assert.equal((await asToken(decodeURIComponent(fresh))(`${server.url}/api/jobs`)).status, 200);

  // The instructor's own link opens the same class, without the admin token.
  const instructor = await newPage(browser);
  await signIn(instructor, server.url, tokens.instructor);
  await instructor.goto(`${server.url}/#/lab`);
  await instructor.waitForSelector('#class-table tr[data-member="student-01"] td[data-passed="true"]');
  assert.match(await instructor.textContent('#lab-view h2'), /Class physics-101/);
  assert.equal(await instructor.locator('#lab-delete').count(), 0, 'only the admin deletes');
  assert.deepEqual(instructor.problems, []);
  // A student's token does not open it.
  const { body: whoami } = await asToken(tokens['student-01'])(`${server.url}/api/whoami`);
  const { status } = await asToken(tokens['student-01'])(`${server.url}/api/workspaces/${whoami.workspace}/class`);
  assert.equal(status, 404);

  // Delete the workspace: its tokens stop.
  await page.click('#lab-delete');
  await page.waitForFunction(() => location.hash === '#/lab');
  const { body: list } = await admin(`${server.url}/api/workspaces`);
  assert.equal(list.workspaces.length, 0);
  assert.equal((await asToken(tokens.instructor)(`${server.url}/api/whoami`)).status, 401);
  assert.deepEqual(page.problems.filter((p) => !/401/.test(p)), []);
});

test('the history names what each run changed and offers same-plant runs to compare', async () => {
  const { server, browser } = ctx;
  const run = (overrides) => admin(`${server.url}/api/jobs`, { method: 'POST', body: JSON.stringify({ preset: 'example1', overrides: { sim: { t_end: 2 }, ...overrides } }) });
  const { body: a } = await run({ controller: { lambda: [12, 4] } });
  const { body: b } = await run({});
  for (const id of [a.id, b.id]) assert.equal((await waitJobFinal(server.url, id, 120_000, admin)).status, 'completed');
  const page = await newPage(browser);
  await signIn(page, server.url, ADMIN);
  await page.goto(`${server.url}/#/jobs/${b.id}`);
  await waitFinal(page);
  assert.match(await page.textContent('#run-title'), /t_end = 2/);
  await page.waitForSelector(`#history-table tr[data-job="${a.id}"] .changes`);
  assert.match(await page.textContent(`#history-table tr[data-job="${a.id}"] .changes`), /λ₁ = 12/);
  const options = await page.$$eval('#compare-with option', (os) => os.map((o) => o.textContent));
  assert.ok(options.some((o) => o.includes(a.id.slice(0, 8)) && o.includes('λ₁ = 12')), options.join(' | '));
  const { body: empty } = await getJSON(`${server.url}/api/health`);
  assert.equal(empty.status, 'ok');
});

test('the #/lab form chooses the exercises a workspace offers, and its students see only those', async () => {
  const { server, browser } = ctx;
  const page = await newPage(browser, { width: 1366, height: 768 });
  await signIn(page, server.url, ADMIN);
  await page.waitForSelector('#lab-link:not([hidden])');
  await page.click('#lab-link');
  const lab = page.locator('#lab-view');
  await lab.getByLabel('Name', { exact: true }).fill('no-exercises');
  await lab.getByLabel('Students', { exact: true }).fill('1');
  // Every exercise is offered until one is unticked (presets/ ships lab1).
  const box = lab.getByRole('checkbox', { name: /lab1/ });
  assert.equal(await box.isChecked(), true);
  await box.uncheck();
  await lab.getByRole('button', { name: 'Create workspace' }).click();
  await page.waitForFunction(() => /^#\/lab\/[^/]+/.test(location.hash));
  const id = decodeURIComponent(await page.evaluate(() => location.hash.split('/')[2]));
  const { body: workspace } = await admin(`${server.url}/api/workspaces/${id}`);
  assert.deepEqual(workspace.exercises, [], JSON.stringify(workspace));
  // Its student lists the paper's presets and no exercise, and cannot submit lab1.
  const { body: made } = await admin(`${server.url}/api/workspaces`);
  assert.ok(made.workspaces.some((w) => w.id === id));
  const { status, body: token } = await admin(`${server.url}/api/workspaces/${id}/members/student-01/token`, { method: 'POST' });
  assert.equal(status, 200, JSON.stringify(token));
  const student = asToken(token.token);
  const { body: list } = await student(`${server.url}/api/presets`);
  assert.deepEqual(list.presets.filter((p) => p.exercise).map((p) => p.name), []);
  assert.ok(list.presets.some((p) => p.name === 'example1'));
  const refused = await student(`${server.url}/api/jobs`, { method: 'POST', body: JSON.stringify({ preset: 'lab1' }) });
  assert.equal(refused.status, 422);
  assert.equal(refused.body.error.details[0].path, 'preset');
  assert.deepEqual(page.problems, []);
});
