// Shared helpers for the browser tests: start the real server on a free port with a fresh
// data folder, launch Debian's headless Chromium through playwright-core, collect console
// problems, and save screenshots under tests/browser/output/.
import { spawn } from 'node:child_process';
import http from 'node:http';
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

/**
 * Wait until `cond()` (sync or async) answers something truthy and answer it: asked every
 * `every` ms, up to `timeout` ms, then an error that says what was awaited (`what`, and the
 * last answer or error); an error with `fatal` set ends the wait at once. The tests' one way to wait on something outside a page.
 */
export async function until(cond, { timeout = 60_000, every = 50, what = 'a condition' } = {}) {
  const deadline = Date.now() + timeout;
  let last;
  for (;;) {
    try {
      const v = await cond();
      if (v) return v;
      last = v;
    } catch (e) {
      if (e.fatal) throw e;
      last = e;
    }
    if (Date.now() > deadline) throw new Error(`waited ${timeout} ms for ${what}; last: ${last instanceof Error ? last.message : JSON.stringify(last)}`);
    await new Promise((r) => { setTimeout(r, every); });
  }
}

/** Two animation frames in the page: what it changed has been laid out and painted. */
export const frames = (page) => page.evaluate(() => new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(r))));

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
  const exit = new Promise((resolve) => child.on('exit', (code, sig) => { exited = { code, sig }; resolve(exited); }));
  /** The process's exit ({code, sig}), or null if it is still running after `ms`. */
  const exitWithin = (ms) => Promise.race([exit, new Promise((r) => { setTimeout(() => r(null), ms).unref(); })]);
  const url = `http://127.0.0.1:${port}`;
  try {
    await until(async () => {
      if (exited) throw Object.assign(new Error(`server exited early (${JSON.stringify(exited)}):\n${log}`), { fatal: true });
      return (await fetch(`${url}/api/health`).catch(() => null))?.status === 200;
    }, { timeout: 60_000, every: 100, what: `GET ${url}/api/health to answer 200` });
  } catch (e) {
    child.kill('SIGKILL');
    throw exited ? new Error(`server exited early (${JSON.stringify(exited)}):\n${log}`) : new Error(`${e.message}\n${log}`);
  }
  /**
   * SIGTERM, what `docker stop` sends: the server shuts down gracefully (SIGKILL after 10 s).
   * The data folder goes with it unless `keepData` (to start it again with restart()).
   */
  const stop = async ({ keepData = opts.keepData } = {}) => {
    if (!exited) {
      child.kill('SIGTERM');
      if (!await exitWithin(10_000)) { child.kill('SIGKILL'); await exit; }
    }
    if (!keepData) fs.rmSync(data, { recursive: true, force: true });
    return exited;
  };
  /** Kill the process as a crash would (SIGKILL): nothing is flushed or handed over. */
  const crash = async () => {
    child.kill('SIGKILL');
    await exit;
  };
  /** The same server again: same port, same data folder (removed by its own stop()). */
  const restart = () => startServer({ ...opts, own: true, port, data, keepData: false });
  return { url, port, data, stop, crash, restart, running: () => !exited, log: () => log };
}

/**
 * A reverse proxy in front of a server, as docs/LAB.md puts one (Caddy, nginx): requests and
 * websocket upgrades go on to `target` (a URL, or a function answering one, read at each
 * request, so that it follows a restarted server); while nothing listens there it answers
 * 502 Bad Gateway, as those proxies do. Answers {url, close}.
 */
export async function startProxy(target) {
  const upstream = () => new URL(typeof target === 'function' ? target() : target);
  const server = http.createServer((req, res) => {
    const up = upstream();
    const fwd = http.request({ host: up.hostname, port: up.port, method: req.method, path: req.url, headers: req.headers }, (r) => {
      res.writeHead(r.statusCode, r.headers);
      r.pipe(res);
    });
    fwd.on('error', () => {
      if (!res.headersSent) res.writeHead(502, { 'content-type': 'text/plain' });
      res.end('502 Bad Gateway');
    });
    req.pipe(fwd);
  });
  server.on('upgrade', (req, socket, head) => {
    const up = upstream();
    const conn = net.connect(Number(up.port), up.hostname, () => {
      conn.write(`${req.method} ${req.url} HTTP/1.1\r\n${Object.entries(req.headers).map(([k, v]) => `${k}: ${v}`).join('\r\n')}\r\n\r\n`);
      conn.write(head);
      conn.pipe(socket);
      socket.pipe(conn);
    });
    const drop = () => { socket.destroy(); conn.destroy(); };
    conn.on('error', () => { socket.end('HTTP/1.1 502 Bad Gateway\r\n\r\n'); });
    socket.on('error', drop);
    conn.on('close', () => socket.destroy());
    socket.on('close', () => conn.destroy());
  });
  const port = await freePort();
  await new Promise((r) => server.listen(port, '127.0.0.1', r));
  return {
    url: `http://127.0.0.1:${port}`,
    close: () => new Promise((r) => { server.closeAllConnections?.(); server.close(() => r()); }),
  };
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

/**
 * Set several `sim` fields of the spec being edited at once, through the raw JSON view: one
 * edit, one validation. Filled one field at a time (dt, then control_dt) the form would pass
 * through specs the server rightly refuses (control_dt / dt not a power of two), and a 422
 * of the live validation would land among the page's console errors if it fired between.
 */
export async function setSim(page, sim) {
  if (!await page.locator('#rawjson').evaluate((d) => d.open)) await page.click('#rawjson summary');
  const spec = await page.evaluate(() => window.__backstep.state.spec);
  await page.fill('#json', JSON.stringify({ ...spec, sim: { ...spec.sim, ...sim } }, null, 2));
  await page.waitForFunction((want) => Object.entries(want).every(([k, v]) => window.__backstep.state.spec.sim[k] === v), sim);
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

/**
 * Ask for a job until its status is final by the service's own constants; answer the job.
 * `get` is the fetch to ask with (asToken(token) on a server with --auth).
 */
export async function waitJobFinal(url, id, timeout = 120_000, get = getJSON) {
  const { body: constants } = await get(`${url}/api/constants`);
  const final = new Set(constants.statuses.filter((s) => s.final).map((s) => s.name));
  return until(async () => {
    const { body: job } = await get(`${url}/api/jobs/${id}`);
    return final.has(job.status) && job;
  }, { timeout, what: `job ${id} to end` });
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
 * `opts` go to startServer; `opts.servers` ({name: opts, ...}) starts several instead, each
 * as ctx[name]. `setup(ctx)` runs once they are up, `teardown(ctx)` after they have
 * stopped: inside the same hooks, since node 20 runs a file's several `before` hooks at once.
 */
export function suite(opts = {}, { setup, teardown } = {}) {
  const ctx = { server: null, browser: null };
  const servers = opts.servers || { server: opts };
  before(async () => {
    for (const [name, o] of Object.entries(servers)) ctx[name] = await startServer(o);
    ctx.browser = await launchBrowser();
    if (setup) await setup(ctx);
  });
  after(async () => {
    if (ctx.browser) await ctx.browser.close();
    for (const name of Object.keys(servers)) if (ctx[name]) await ctx[name].stop({ keepData: false });
    if (teardown) await teardown(ctx);
  });
  return ctx;
}

/** Open the page signed in with `token` (a join link, #token=...) and wait until it is ready. */
export async function signIn(page, url, token) {
  await page.goto(`${url}/#token=${token}`);
  await page.waitForFunction(() => window.__backstep?.ready === true, null, { timeout: 30_000 });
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
