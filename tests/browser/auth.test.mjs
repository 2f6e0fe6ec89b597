// Sign-in on a server started with --auth (SPEC 6.6): a join link signs a student in, the
// page says who is signed in, and the student's runs draw; without a token the page asks.
import { test, before, after } from 'node:test';
import assert from 'node:assert/strict';
import { startServer, launchBrowser, newPage, getJSON } from './helpers.mjs';

const ADMIN = 'browser-admin-token-0123456789';
let server;
let browser;

before(async () => {
  server = await startServer({ args: ['--auth'], env: { BACKSTEP_ADMIN_TOKEN: ADMIN } });
  browser = await launchBrowser();
});

after(async () => {
  if (browser) await browser.close();
  if (server) await server.stop();
});

test('a join link signs the student in and its run streams; no token asks for one', async () => {
  const { status, body: lab } = await getJSON(`${server.url}/api/workspaces`, {
    method: 'POST', headers: { 'content-type': 'application/json', authorization: `Bearer ${ADMIN}` },
    body: JSON.stringify({ name: 'lab1', students: 2 }),
  });
  assert.equal(status, 201, JSON.stringify(lab));

  const anonymous = await newPage(browser);
  await anonymous.goto(server.url);
  await anonymous.waitForSelector('#signin', { timeout: 30_000 });
  assert.match(await anonymous.textContent('#signin'), /needs a token/);

  const page = await newPage(browser);
  await page.goto(`${server.url}/#token=${lab.student_tokens[1]}`);
  await page.waitForFunction(() => window.__backstep && window.__backstep.ready === true, null, { timeout: 30_000 });
  await page.waitForSelector('#who');
  assert.equal(await page.textContent('#who'), 'Signed in as student-02 (student, lab1)');
  assert.ok(!(await page.evaluate(() => location.hash.includes('token'))), 'the token leaves the address bar');
  await page.selectOption('#preset', 'example1');
  await page.waitForFunction(() => window.__backstep.state.presetName === 'example1' && window.__backstep.state.spec);
  await page.click('#run');
  await page.waitForFunction(() => { const r = window.__backstep.state.run; return r && r.final && r.summary; }, null, { timeout: 120_000 });
  assert.equal(await page.evaluate(() => window.__backstep.state.run.via), 'stream', 'the websocket carried the token');
  const id = await page.evaluate(() => window.__backstep.state.run.id);
  const { body: job } = await getJSON(`${server.url}/api/jobs/${id}`, { headers: { authorization: `Bearer ${ADMIN}` } });
  assert.equal(job.owner.member, 'student-02');
  assert.deepEqual(page.problems, []);
});
