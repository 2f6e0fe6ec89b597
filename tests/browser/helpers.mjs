// Shared helpers for the browser tests: start the real server on a free port with a fresh
// data folder, launch Debian's headless Chromium through playwright-core, collect console
// problems, and save screenshots under tests/browser/output/.
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import net from 'node:net';
import os from 'node:os';
import path from 'node:path';
import { fileURLToPath } from 'node:url';
import { before, after } from 'node:test';
import { chromium } from 'playwright-core';

const here = path.dirname(fileURLToPath(import.meta.url));
export const repoRoot = path.resolve(here, '..', '..');
export const outputDir = path.join(here, 'output');

export function freePort() {
  return new Promise((resolve, reject) => {
    const srv = net.createServer();
    srv.unref();
    srv.on('error', reject);
    srv.listen(0, '127.0.0.1', () => {
      const { port } = srv.address();
      srv.close(() => resolve(port));
    });
  });
}

const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

/**
 * Start `backstep serve` (BACKSTEP_BIN, default target/debug/backstep) on a free port with a
 * temporary --data folder and wait for GET /api/health. BACKSTEP_URL instead points the tests
 * at a server that is already running (nothing is started or stopped then). `cwd` is the
 * server's working folder (the repository by default), `args` and `env` are added to its own.
 */
export async function startServer(opts = {}) {
  const { cwd = repoRoot, args = [], env = {}, own = false, port: fixedPort, data: fixedData } = opts;
  if (process.env.BACKSTEP_URL && !own) {
    return { url: process.env.BACKSTEP_URL.replace(/\/$/, ''), stop: async () => {}, log: () => '' };
  }
  const bin = process.env.BACKSTEP_BIN || path.join(repoRoot, 'target', 'debug', 'backstep');
  if (!fs.existsSync(bin)) throw new Error(`server binary ${bin} is missing: run \`cargo build\` first (or set BACKSTEP_BIN / BACKSTEP_URL)`);
  const port = fixedPort || await freePort();
  const data = fixedData || fs.mkdtempSync(path.join(os.tmpdir(), 'backstep-browser-'));
  let log = '';
  const child = spawn(bin, ['serve', '--addr', `127.0.0.1:${port}`, '--data', data, ...args], {
    cwd, stdio: ['ignore', 'pipe', 'pipe'], env: { ...process.env, RUST_LOG: process.env.RUST_LOG || 'warn', ...env },
  });
  child.stdout.on('data', (d) => { log += d; });
  child.stderr.on('data', (d) => { log += d; });
  let exited = null;
  child.on('exit', (code, sig) => { exited = { code, sig }; });
  const url = `http://127.0.0.1:${port}`;
  const deadline = Date.now() + 60_000;
  for (;;) {
    if (exited) throw new Error(`server exited early (${JSON.stringify(exited)}):\n${log}`);
    try {
      const res = await fetch(`${url}/api/health`);
      if (res.status === 200) break;
    } catch { /* not up yet */ }
    if (Date.now() > deadline) { child.kill('SIGKILL'); throw new Error(`server did not answer /api/health within 60 s:\n${log}`); }
    await sleep(100);
  }
  const stop = async () => {
    if (!exited) {
      child.kill('SIGTERM');
      for (let i = 0; i < 50 && !exited; i++) await sleep(100);
      if (!exited) child.kill('SIGKILL');
    }
    if (!opts.keepData) fs.rmSync(data, { recursive: true, force: true });
  };
  /** Kill the process as a crash would (SIGKILL): nothing is flushed or handed over. */
  const crash = async () => {
    child.kill('SIGKILL');
    for (let i = 0; i < 100 && !exited; i++) await sleep(50);
  };
  /** The same server again: same port, same data folder. */
  const restart = () => startServer({ ...opts, own: true, port, data });
  return { url, port, data, stop, crash, restart, log: () => log };
}

export async function launchBrowser() {
  const executablePath = process.env.CHROMIUM || '/usr/bin/chromium';
  return chromium.launch({
    executablePath,
    headless: true,
    args: ['--no-sandbox', '--disable-gpu', '--disable-background-networking', '--disable-quic', '--no-first-run',
      '--disable-component-update', '--disable-sync', '--disable-dev-shm-usage'],
  });
}

/** A new page whose console errors, page errors and failed requests are collected. */
export async function newPage(browser, { width = 1440, height = 1000 } = {}) {
  const context = await browser.newContext({ viewport: { width, height }, acceptDownloads: true });
  const page = await context.newPage();
  const problems = [];
  page.on('console', (msg) => { if (msg.type() === 'error') problems.push(`console.error: ${msg.text()}`); });
  page.on('pageerror', (err) => problems.push(`pageerror: ${err.message}`));
  page.on('requestfailed', (req) => {
    const f = req.failure();
    // Downloads and aborted navigations are not page problems.
    if (f && !/ERR_ABORTED/.test(f.errorText)) problems.push(`requestfailed: ${req.url()} ${f.errorText}`);
  });
  page.problems = problems;
  return page;
}

export async function screenshot(page, name, opts = {}) {
  fs.mkdirSync(outputDir, { recursive: true });
  const file = path.join(outputDir, `${name}.png`);
  if (opts.fullPage !== false) await page.evaluate(() => window.scrollTo(0, 0));
  await page.screenshot({ path: file, fullPage: true, ...opts });
  return file;
}

export async function getJSON(url, init) {
  const res = await fetch(url, init);
  const text = await res.text();
  let body = null;
  try { body = JSON.parse(text); } catch { body = text; }
  return { status: res.status, body };
}

/** Open the page and wait until the dashboard has loaded its presets. */
export async function openDashboard(page, url) {
  await page.goto(url);
  await page.waitForFunction(() => window.__backstep && window.__backstep.ready === true, null, { timeout: 30_000 });
}

/** Wait for the run on screen to reach a final status and the page to have drawn it all. */
export async function waitFinal(page, timeout = 120_000) {
  await page.waitForFunction(() => {
    const r = window.__backstep && window.__backstep.state.run;
    return r && r.final && r.summary && !window.__backstep.board.busy();
  }, null, { timeout });
}

/** POST a job and answer it (202 expected). */
export async function submitJob(url, body) {
  const { status, body: job } = await getJSON(`${url}/api/jobs`, {
    method: 'POST', headers: { 'content-type': 'application/json' }, body: JSON.stringify(body),
  });
  if (status !== 202) throw new Error(`POST /api/jobs answered ${status}: ${JSON.stringify(job)}`);
  return job;
}

/** Poll a job until its status is final by the service's own constants; answer the job. */
export async function waitJobFinal(url, id, timeout = 120_000) {
  const { body: constants } = await getJSON(`${url}/api/constants`);
  const final = new Set(constants.statuses.filter((s) => s.final).map((s) => s.name));
  const deadline = Date.now() + timeout;
  for (;;) {
    const { body: job } = await getJSON(`${url}/api/jobs/${id}`);
    if (final.has(job.status)) return job;
    if (Date.now() > deadline) throw new Error(`job ${id} still ${job.status} after ${timeout} ms`);
    await sleep(50);
  }
}

/** Submit a job and wait until it has ended: what a test needs before it opens the page. */
export async function finishedJob(url, body) {
  const job = await submitJob(url, body);
  return waitJobFinal(url, job.id);
}

/**
 * A single run long enough to be watched while it runs: 200 s at dt = 1e-5 is 20 million
 * steps (the service's limit per run), several seconds even on a fast machine, so states
 * in the middle of it are there to be seen. Tests cancel it once they have seen them. The
 * presets hold the controller for 1 ms, which is not dt times a power of two here (SPEC
 * 6.1): the controller runs at every step instead.
 */
export const SLOW_RUN = { sim: { t_end: 200, dt: 0.00001, control_dt: 0.00001 } };

/**
 * Run axe-core (from npm, injected into the page) over the whole page and answer the
 * violations of impact "critical" or "serious", each as "rule: target (message)".
 */
export async function axeProblems(page) {
  await page.addScriptTag({ path: path.join(repoRoot, 'node_modules', 'axe-core', 'axe.min.js') });
  const result = await page.evaluate(() => window.axe.run(document, { resultTypes: ['violations'] }));
  return result.violations.filter((v) => v.impact === 'critical' || v.impact === 'serious')
    .flatMap((v) => v.nodes.map((n) => `${v.id} (${v.impact}): ${n.target.join(' ')} — ${n.failureSummary.replace(/\s+/g, ' ').slice(0, 200)}`));
}

/**
 * One server and one browser for a test file: registers the `before` and `after` hooks of
 * node:test and answers an object whose `server` and `browser` are set once they are up.
 * `opts` go to startServer.
 */
export function suite(opts = {}) {
  const ctx = { server: null, browser: null };
  before(async () => {
    ctx.server = await startServer(opts);
    ctx.browser = await launchBrowser();
  });
  after(async () => {
    if (ctx.browser) await ctx.browser.close();
    if (ctx.server) await ctx.server.stop();
  });
  return ctx;
}

/**
 * Wait until every plot card shows `samples` (a number, or "n1,n2" for an overlay): the
 * board sets `data-drawn` on a card once all its charts (or its SVG) show those samples.
 */
export async function waitDrawn(page, samples, timeout = 60_000) {
  await page.waitForFunction((n) => {
    const cards = [...document.querySelectorAll('.plot-card')];
    return cards.length > 0 && cards.every((c) => c.dataset.drawn === String(n));
  }, samples, { timeout });
}

/** A fetch with a bearer token; answers {status, body}. */
export function asToken(token) {
  return (url, init = {}) => getJSON(url, {
    ...init, headers: { ...(init.body ? { 'content-type': 'application/json' } : {}), ...(init.headers || {}), authorization: `Bearer ${token}` },
  });
}
