// Sign-in on a server started with --auth (SPEC 6.6): a join link signs a student in, the
// page says who is signed in, and the student's runs draw; without a token the page asks.
import { test } from 'node:test';
import assert from 'node:assert/strict';
import { suite, signIn, newPage, getJSON, axeProblems } from './helpers.mjs';

const ADMIN = 'browser-admin-token-0123456789';
const ctx = suite({ args: ['--auth'], env: { BACKSTEP_ADMIN_TOKEN: ADMIN } });

test('a join link signs the student in and its run streams; no token asks for one', async () => {
  const { status, body: lab } = await getJSON(`${ctx.server.url}/api/workspaces`, {
    method: 'POST', headers: { 'content-type': 'application/json', authorization: `Bearer ${ADMIN}` },
    body: JSON.stringify({ name: 'lab1', students: 2 }),
  });
  assert.equal(status, 201, JSON.stringify(lab));

  const anonymous = await newPage(ctx.browser);
  await anonymous.goto(ctx.server.url);
  await anonymous.waitForSelector('#signin', { timeout: 30_000 });
  // The dialog speaks plain words, has a name, and nothing behind it speaks of the API.
  const dialog = anonymous.getByRole('dialog', { name: 'Sign in to this lab' });
  assert.match(await dialog.textContent(), /needs a token: open the join link your instructor gave you/);
  assert.doesNotMatch(await dialog.textContent(), /Authorization|Bearer|unauthorized|401/i);
  assert.equal(await anonymous.evaluate(() => document.activeElement.name), 'token', 'the token field has the focus');
  await anonymous.waitForLoadState('networkidle');
  const behind = await anonymous.evaluate(() => document.body.innerText);
  assert.doesNotMatch(behind, /unauthorized/i);
  assert.doesNotMatch(behind, /Spec is valid/);
  assert.deepEqual(await axeProblems(anonymous), [], 'axe-core on the sign-in dialog');

  const page = await newPage(ctx.browser);
  await signIn(page, ctx.server.url, lab.student_tokens[1]);
  await page.waitForSelector('#who');
  assert.equal(await page.textContent('#who'), 'Signed in as student-02 (student, lab1)');
  // Signed in, axe-core finds no serious or critical problem (the "Signed in as" contrast).
  await page.waitForSelector('#validation .ok, #validation .warnings');
  assert.deepEqual(await axeProblems(page), [], 'axe-core on the signed-in page');
  assert.ok(!(await page.evaluate(() => location.hash.includes('token'))), 'the token leaves the address bar');
  await page.selectOption('#preset', 'example1');
  await page.waitForFunction(() => window.__backstep.state.presetName === 'example1' && window.__backstep.state.spec);
  await page.click('#run');
  await page.waitForFunction(() => { const r = window.__backstep.state.run; return r && r.final && r.summary; }, null, { timeout: 120_000 });
  assert.equal(await page.evaluate(() => window.__backstep.state.run.via), 'stream', 'the websocket carried the token');
  const id = await page.evaluate(() => window.__backstep.state.run.id);
  const { body: job } = await getJSON(`${ctx.server.url}/api/jobs/${id}`, { headers: { authorization: `Bearer ${ADMIN}` } });
  assert.equal(job.owner.member, 'student-02');
  assert.deepEqual(page.problems, []);
});
