// Diagnostic: a Chromium performance trace (CDP Tracing) of the 200,001-sample run of
// dashboard.mjs part 3, from Run to the end of the redraw after the final frame. Prints the
// renderer main thread's tasks, their CPU time in all and the longest by CPU time (thread
// time, so that the waits for a core of a loaded machine are left out: a task far longer
// in wall time than in CPU time was waiting, not working); with TREE=1 also each task over
// 50 ms of wall time as a tree of its events. The trace stays in the file given (open it in
// chrome://tracing or Perfetto).
//   BACKSTEP_BIN=target/release/backstep node tests/browser/bench/trace-large.mjs [trace.json]
//   TREE=1 BACKSTEP_URL=http://127.0.0.1:8080 node tests/browser/bench/trace-large.mjs
import { startServer, launchBrowser, newPage, openDashboard, waitFinal } from '../helpers.mjs';
import fs from 'node:fs';

const out = process.argv[2] || '/tmp/backstep-trace.json';
const server = await startServer();
const browser = await launchBrowser();
try {
  const big = await newPage(browser, { width: 1440, height: 900 });
  await openDashboard(big, server.url);
  await big.waitForFunction(() => window.__backstep.state.presetName === 'example1');
  await big.fill('[data-path="sim.t_end"]', '200');
  await big.fill('[data-path="sim.sample_dt"]', '0.001');
  await big.waitForFunction(() => window.__backstep.state.spec.sim.sample_dt === 0.001 && window.__backstep.state.spec.sim.t_end === 200);
  await browser.startTracing(big, { path: out, categories: ['devtools.timeline', 'disabled-by-default-devtools.timeline', 'v8.execute', 'blink', 'cc', 'toplevel', 'disabled-by-default-v8.gc'] });
  await big.click('#run');
  await waitFinal(big, 300_000);
  await browser.stopTracing();
  await big.context().close();
} finally {
  await browser.close();
  await server.stop();
}
const trace = JSON.parse(fs.readFileSync(out, 'utf8'));
const ev = trace.traceEvents || trace;
const names = new Map();
for (const e of ev) if (e.name === 'thread_name') names.set(`${e.pid}:${e.tid}`, e.args.name);
const mainKeys = [...names].filter(([, n]) => n === 'CrRendererMain').map(([k]) => k);
const byThread = new Map();
for (const e of ev) { const k = `${e.pid}:${e.tid}`; if (mainKeys.includes(k) && e.ph === 'X') (byThread.get(k) || byThread.set(k, []).get(k)).push(e); }
for (const [k, list] of byThread) {
  list.sort((a, b) => a.ts - b.ts);
  const top = list.filter((e) => e.name === 'ThreadControllerImpl::RunTask');
  const cpu = top.map((e) => (e.tdur || 0) / 1000).sort((a, b) => b - a);
  console.log(`main thread ${k}: ${top.length} tasks, CPU ${cpu.reduce((a, b) => a + b, 0).toFixed(0)} ms in all; over 10 ms of CPU: ${cpu.filter((x) => x > 10).length}; the longest: ${cpu.slice(0, 8).map((x) => x.toFixed(0)).join(', ')} ms`);
  const long = top.filter((e) => e.dur > 50_000);
  console.log(`  over 50 ms of wall time (tracing slows the page): ${long.length}${long.length ? ` (wall / CPU: ${long.map((e) => `${(e.dur / 1000).toFixed(0)} / ${((e.tdur || 0) / 1000).toFixed(0)}`).join(', ')} ms)` : ''}`);
}
if (!process.env.TREE) process.exit(0);
for (const [k, list] of byThread) {
  list.sort((a, b) => a.ts - b.ts);
  const tasks = list.filter((e) => (e.name === 'ThreadControllerImpl::RunTask' || e.name === 'RunTask') && e.dur > 50_000);
  if (!tasks.length) continue;
  console.log(`thread ${k}: ${tasks.length} tasks over 50 ms`);
  const t0 = list[0].ts;
  for (const t of tasks) {
    const inside = list.filter((e) => e !== t && e.ts >= t.ts && e.ts + (e.dur || 0) <= t.ts + t.dur && e.dur > 3_000);
    console.log(`  at ${((t.ts - t0) / 1e6).toFixed(2)} s: ${(t.dur / 1000).toFixed(1)} ms`);
    // A tree: each event under the innermost one that holds it.
    const stack = [];
    for (const e of inside) {
      while (stack.length && stack.at(-1).ts + stack.at(-1).dur < e.ts + e.dur) stack.pop();
      if (stack.length < 7) console.log(`    ${'  '.repeat(stack.length)}${e.name} ${(e.dur / 1000).toFixed(1)}${e.args?.data?.functionName ? ` ${e.args.data.functionName}` : ''}${e.args?.data?.url ? ` ${String(e.args.data.url).split('/').pop()}:${e.args.data.lineNumber}` : ''}`);
      stack.push(e);
    }
  }
}
