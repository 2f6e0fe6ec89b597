// backstep dashboard: configure a job, run it, watch it stream, compare runs.
import { h, button, $, fmt, clone, mergePatch, applyPatch, patchHasNull, parentPath, downloadJSON, shortId, timeAgo, sub, isObj, badge, getPath, words } from './util.js';
import { api, FINISHED, EARLY } from './api.js';
import { renderForm, structureKey } from './form.js';
import { PlotBoard, color } from './plots.js';
import { renderSummary, renderCompareTable, renderHistory, endedText } from './tables.js';
import { bandRun, renderStatistics, renderDifferences } from './ensemble.js';

const S = {
  presets: [],
  presetName: null,
  presetSpec: null,
  spec: null,
  structure: '',
  validateSeq: 0,
  validateTimer: 0,
  run: null,          // the run on screen (single-run or ensemble view)
  compare: null,      // runs in the overlay view
  ws: null,
  history: [],
  total: 0,
  selected: new Set(),
  submittedId: null,
};

const big = localStorage.getItem('backstep.big') === '1';
document.body.classList.toggle('big', big);
const board = new PlotBoard($('#plots'), { big });
// In the ensemble view: pick one member of one variant and plot its own trajectory.
let picker = $('#runbar').appendChild(h('div'));

// Exposed for the browser tests and for curious students in the devtools console.
window.__backstep = {
  state: S,
  board,
  stats: () => board.stats(),
  redraws: () => board.redraws,
  bench: (frames) => board.bench(frames),
  ready: false,
};

// ---- presets and the form ---------------------------------------------------------------

async function loadPresets() {
  const sel = $('#preset');
  try {
    S.presets = (await api.presets()).presets || [];
  } catch (e) {
    showGeneral(`Could not load presets: ${e.message}`);
  }
  sel.replaceChildren(h('option', { value: '' }, '— custom (no preset) —'),
    ...S.presets.map((p) => h('option', { value: p.name, title: p.description }, p.description ? `${p.name} — ${p.description}` : p.name)));
}

async function choosePreset(name, { keepSpec = false } = {}) {
  S.presetName = name || null;
  $('#preset').value = name || '';
  if (!name) { S.presetSpec = null; if (!keepSpec) setSpec(S.spec || {}); return; }
  try {
    S.presetSpec = (await api.preset(name)).spec;
  } catch (e) {
    showGeneral(`Could not load preset ${name}: ${e.message}`);
    return;
  }
  const p = S.presets.find((x) => x.name === name);
  $('#preset-desc').textContent = p?.description || '';
  if (!keepSpec) setSpec(clone(S.presetSpec));
  else updateRequestPreview();
}

/** Build the form anew, so every input edits S.spec (a new object, or a new structure). */
function rebuild() {
  S.structure = structureKey(S.spec);
  renderForm($('#form'), S.spec, onFormChange);
}

function setSpec(spec) {
  S.spec = spec;
  rebuild();
  syncJson();
  validateSoon(0);
}

function onFormChange(structural) {
  if (structural || structureKey(S.spec) !== S.structure) rebuild();
  syncJson();
  validateSoon();
}

function syncJson() {
  const ta = $('#json');
  if (document.activeElement !== ta) ta.value = JSON.stringify(S.spec, null, 2);
  $('#json-error').textContent = '';
  updateRequestPreview();
}

function onJsonInput() {
  let parsed;
  const msg = $('#json-error');
  try {
    parsed = JSON.parse($('#json').value);
  } catch (e) {
    msg.textContent = `Not valid JSON yet: ${e.message}`;
    return;
  }
  msg.textContent = isObj(parsed) ? '' : 'The spec must be a JSON object';
  if (msg.textContent) return;
  S.spec = parsed;
  rebuild();
  updateRequestPreview();
  validateSoon();
}

/** What Run sends: the preset plus a merge patch when that expresses the edit, else the full spec. */
function requestBody() {
  if (S.presetName && S.presetSpec) {
    const patch = mergePatch(S.presetSpec, S.spec);
    if (!patch) return { preset: S.presetName };
    if (!patchHasNull(patch)) return { preset: S.presetName, overrides: patch };
  }
  return clone(S.spec);
}

function updateRequestPreview() {
  const body = requestBody();
  $('#request-preview').textContent = !body.preset ? 'Run sends the full spec above.'
    : `Run sends preset "${body.preset}" ${body.overrides ? `with overrides ${JSON.stringify(body.overrides)}` : 'unchanged'}`;
  $('#changed-count').textContent = body.overrides ? `${countLeaves(body.overrides)} changed` : body.preset ? 'preset values' : 'custom spec';
}

function countLeaves(o) {
  return isObj(o) ? Object.values(o).reduce((a, v) => a + countLeaves(v), 0) : 1;
}

// ---- validation and problems beside fields ----------------------------------------------

function validateSoon(delay = 350) {
  clearTimeout(S.validateTimer);
  S.validateTimer = setTimeout(validate, delay);
}

async function validate() {
  const seq = ++S.validateSeq;
  const body = requestBody();
  try {
    const res = await api.validate(body);
    if (seq !== S.validateSeq) return;
    showProblems([], res?.warnings || []);
  } catch (e) {
    if (seq !== S.validateSeq) return;
    if (e.status === 422) showProblems(e.details, [], e.body?.error?.message);
    else if (e.status === 404) showProblems([], [], null, 'This server has no /api/validate; problems show when you press Run.');
    else showProblems([], [], null, `Validation failed: ${e.message}`);
  }
}

/** Find the form element for a path, walking up to a parent field when needed. */
function locate(path) {
  let p = path.replace(/^(overrides|spec)\./, '');
  while (p) {
    const input = document.querySelector(`#form [data-path="${CSS.escape(p)}"]`);
    if (input) return { field: input.closest('.field, .subhead'), input };
    const field = document.querySelector(`#form [data-field="${CSS.escape(p)}"]`);
    if (field) return { field, input: null };
    p = parentPath(p);
  }
  return null;
}

function showProblems(errors, warnings, message, note) {
  for (const el of document.querySelectorAll('#form .has-error, #form .has-warn, #form .invalid')) el.classList.remove('has-error', 'has-warn', 'invalid');
  for (const el of document.querySelectorAll('#form .field-error, #form .field-warn')) el.replaceChildren();
  const general = [];
  for (const d of errors) {
    const loc = locate(d.path || '');
    if (!loc?.field) { general.push(d); continue; }
    loc.field.classList.add('has-error');
    if (loc.input) loc.input.classList.add('invalid');
    loc.field.querySelector('.field-error').append(h('div', { class: 'problem', dataset: { path: d.path } }, h('code', null, d.path), ' ', d.reason));
    const sec = loc.field.closest('details');
    if (sec) sec.open = true;
  }
  for (const w of warnings) {
    const loc = w.path && locate(w.path);
    if (loc?.field) {
      loc.field.classList.add('has-warn');
      loc.field.querySelector('.field-warn').append(h('div', { class: 'problem' }, '⚠ ', w.message));
    }
  }
  const box = $('#validation');
  const count = (a, what) => `${a.length} ${what}${a.length > 1 ? 's' : ''}`;
  box.replaceChildren();
  if (errors.length) {
    box.append(h('div', { class: 'errors' },
      h('strong', null, `✖ ${count(errors, 'problem')} — the run cannot start`),
      h('ul', null, errors.map((d) => h('li', null, h('a', { href: '#', onclick: (ev) => { ev.preventDefault(); focusPath(d.path); } }, h('code', null, d.path || '(spec)')), ' ', d.reason)))));
  } else if (message) box.append(h('div', { class: 'errors' }, message));
  if (warnings.length) {
    box.append(h('div', { class: 'warnings' }, h('strong', null, `⚠ ${count(warnings, 'warning')} (the run can start)`),
      h('ul', null, warnings.map((w) => h('li', null, w.path ? h('code', null, w.path) : null, ' ', w.message)))));
  }
  if (!errors.length && !warnings.length && !message) box.append(h('div', { class: 'ok' }, note || '✔ Spec is valid'));
  $('#run').disabled = false;
  if (general.length) box.prepend(h('div', { class: 'errors general' }, general.map((d) => h('div', null, h('code', null, d.path || '(spec)'), ' ', d.reason))));
}

function focusPath(path) {
  const loc = locate(path || '');
  if (!loc) return;
  (loc.input || loc.field).scrollIntoView({ block: 'center', behavior: 'smooth' });
  loc.input?.focus();
}

function showGeneral(msg) {
  $('#validation').prepend(h('div', { class: 'errors general' }, msg));
}

// ---- running and streaming ----------------------------------------------------------------

async function runJob() {
  const btn = $('#run');
  btn.disabled = true;
  clearTimeout(S.validateTimer);
  try {
    const job = await api.submit(requestBody());
    S.submittedId = job.id;
    S.submittedJob = job;
    showProblems([], job.warnings || []);
    location.hash = `#/jobs/${job.id}`;
  } catch (e) {
    if (e.status === 422) {
      showProblems(e.details, [], e.body?.error?.message);
      if (e.details.length) focusPath(e.details[0].path);
    } else if (e.status === 503) showGeneral('The server queue is full; try again in a few seconds.');
    else showGeneral(`Could not start the run: ${e.message}`);
  } finally {
    btn.disabled = false;
  }
}

function runLabel(job) {
  const beta = getPath(job.spec, 'controller.beta');
  const e = job.ensemble;
  const k = e && e.variants.length;
  return `${job.preset || 'custom'} #${shortId(job.id)}${typeof beta === 'number' ? ` β=${fmt(beta, 4)}` : ''}${e ? ` · ensemble ×${e.runs}${k > 1 ? `, ${k} variants` : ''}` : ''}`;
}

function newRun(job) {
  return {
    id: job.id, job, label: runLabel(job), spec: job.spec || null, status: job.status,
    names: null, cols: { t: [] }, samples: 0, summary: job.summary || null, final: FINISHED.has(job.status),
    error: job.error || null, ens: !!job.ensemble, stats: job.statistics || null,
  };
}

/** A trajectory answer into a run's columns. */
function setTraj(run, tr) {
  run.names = tr.names || Object.keys(tr.columns);
  run.cols = tr.columns;
  run.samples = (tr.columns.t || []).length;
  return run;
}

function closeStream() {
  if (S.ws) { S.ws.onclose = null; S.ws.onmessage = null; S.ws.onerror = null; try { S.ws.close(); } catch { /* closed */ } S.ws = null; }
}

async function openJob(id) {
  closeStream();
  S.compare = null;
  document.body.dataset.view = 'run';
  let job;
  try {
    job = S.submittedJob?.id === id ? S.submittedJob : await api.job(id);
  } catch (e) {
    setRunHeader(null);
    $('#status-line').textContent = e.status === 404 ? `No job with id ${id} on this server.` : `Could not load job ${id}: ${e.message}`;
    return;
  }
  const own = S.submittedId === id;
  S.submittedJob = null;
  if (!own && job.spec) {
    // Reopened from a URL or the history: show its configuration so it can be tweaked and rerun.
    await choosePreset(job.preset, { keepSpec: true });
    setSpec(clone(job.spec));
  }
  const run = newRun(job);
  S.run = run;
  renderPicker(run);
  setRunHeader(run);
  renderBanner(run);
  renderSummaryBox(run);
  if (run.ens) { drawBands(run); if (!run.final) stream(run); } else if (run.final) await loadTrajectory(run);
  else { board.setRuns([run]); stream(run); }
  updateStatus(run);
}

async function loadTrajectory(run) {
  run.via = run.via ? `${run.via}+trajectory` : 'trajectory';
  try {
    setTraj(run, await api.trajectory(run.id));
  } catch (e) {
    $('#status-line').textContent = `Could not load the trajectory: ${e.message}`;
  }
  if (S.run === run) { board.setRuns([run]); updateStatus(run); }
}

function stream(run) {
  run.via = 'stream';
  const ws = new WebSocket(api.streamUrl(run.id));
  S.ws = ws;
  ws.onmessage = (ev) => {
    let msg;
    try { msg = JSON.parse(ev.data); } catch { return; }
    if (S.run !== run) return;
    if (msg.type === 'hello') {
      const j = msg.job;
      if (j) { run.job = { ...run.job, ...j }; run.status = j.status; run.spec = j.spec || run.spec; run.stats = j.statistics || run.stats; }
      if (run.ens) return;
      run.names = msg.names || run.names;
      run.cols = Object.fromEntries(run.names.map((name) => [name, []]));
      run.samples = 0;
      board.setRuns([run]);
    } else if (msg.type === 'samples') {
      const start = msg.start ?? run.samples;
      const c = msg.columns || {};
      const len = (c.t || []).length;
      const skip = Math.max(0, run.samples - start); // never repeat a sample
      if (start > run.samples) console.warn(`stream gap: expected ${run.samples}, got ${start}`);
      for (const [name, arr] of Object.entries(c)) {
        const dst = (run.cols[name] ||= []);
        for (let i = skip; i < arr.length; i++) dst.push(arr[i]);
      }
      run.samples += Math.max(0, len - skip);
      board.dirty();
    } else if (msg.type === 'ensemble_progress') {
      run.ensemble = { done: msg.done, runs: msg.runs };
      run.stats = msg.statistics || run.stats;
      renderSummaryBox(run);
    }
    if (/^(samples|ensemble_progress)$/.test(msg.type)) {
      if (run.status === 'queued') run.status = 'running';
      scheduleStatus(run);
    } else if (msg.type === 'final') {
      run.final = true;
      run.status = msg.status;
      run.summary = msg.summary || run.summary;
      run.error = msg.error || null;
      run.stats = msg.statistics || run.stats;
      finishRun(run);
    }
  };
  ws.onclose = () => {
    if (S.ws === ws) S.ws = null;
    if (!run.final && S.run === run) {
      // The socket went away before the final frame: fetch what the server has.
      $('#status-line').textContent = 'Stream closed early; loading the stored result…';
      api.job(run.id).then((job) => {
        run.job = job; run.status = job.status; run.summary = job.summary; run.final = FINISHED.has(job.status);
        if (job.statistics) run.stats = job.statistics;
        if (run.final) { finishRun(run); if (!run.ens) loadTrajectory(run); } else setTimeout(() => { if (S.run === run) stream(run); }, 1000);
      }).catch((e) => { $('#status-line').textContent = `Lost the stream: ${e.message}`; });
    }
  };
}

function finishRun(run) {
  closeStream();
  if (run.ens) drawBands(run); else board.dirty();
  setRunHeader(run);
  updateStatus(run);
  renderBanner(run);
  renderSummaryBox(run);
  loadHistory();
  // The job object after the end carries the authoritative summary and timestamps.
  api.job(run.id).then((job) => {
    if (S.run !== run) return;
    run.job = job;
    if (job.summary) run.summary = job.summary;
    if (run.ens && job.statistics && !run.stats?.bands) { run.stats = job.statistics; drawBands(run); }
    renderSummaryBox(run);
    renderBanner(run);
    board.dirty();
  }).catch(() => {});
}

let statusPending = false;
function scheduleStatus(run) {
  if (statusPending) return;
  statusPending = true;
  requestAnimationFrame(() => { statusPending = false; updateStatus(run); });
}

function updateStatus(run) {
  if (!run) return;
  const tEnd = run.spec?.sim?.t_end;
  const t = run.cols.t?.at(-1) ?? 0;
  // An ensemble counts members done; a single run its simulated time.
  const e = run.ensemble || {};
  const N = e.runs || run.job.ensemble?.runs || 1;
  const done = e.done ?? run.job.progress?.runs_done ?? run.stats?.runs ?? 0;
  progress(run.ens ? done / N : run.final && !run.summary?.ended_at ? 1 : tEnd ? Math.min(1, t / tEnd) : 0,
    run.final ? (EARLY.has(run.status) ? 'early' : 'done') : 'live');
  const parts = [badge(run.status)];
  const m = run.member?.run;
  if (run.ens) parts.push(h('span', { id: 'members' }, ` ${done} / ${N} members done`), ` · variants: ${run.job.ensemble.variants.join(', ')}`, m ? ` · plotted: ${m.label.replace(/.* · /, '')}, ${m.samples} samples` : '');
  else parts.push(` t = ${t.toFixed(2)}${tEnd ? ` / ${fmt(tEnd)}` : ''} s · ${run.samples} samples`);
  if (run.final && run.summary?.wall_ms != null) parts.push(` · simulated in ${fmt(run.summary.wall_ms, 3)} ms`);
  if (board.redrawTimes.length > 2 && !run.final && !run.ens) {
    const tt = board.redrawTimes;
    const span = (tt[tt.length - 1] - tt[0]) / 1000;
    if (span > 0) parts.push(` · ${Math.round((tt.length - 1) / span)} redraws/s`);
  }
  $('#status-line').replaceChildren(...parts);
}

function progress(frac, cls = '') {
  const fill = $('#progress-fill');
  fill.style.width = `${frac * 100}%`;
  fill.className = cls;
  $('#progress').setAttribute('aria-valuenow', Math.round(frac * 100));
}

function renderPicker(run, err) {
  const el = h('div', { id: 'member-pick', hidden: true });
  picker.replaceWith(el);
  picker = el;
  if (!run?.ens) return;
  el.hidden = false;
  const e = run.job.ensemble;
  const m = run.member;
  const p = run.pick || {}; // the last member asked for, shown or not
  const k = h('input', { type: 'number', class: 'in', id: 'member-k', min: 0, max: e.runs - 1, value: p.k ?? 0, 'aria-label': 'member index' });
  const v = h('select', { id: 'member-variant', 'aria-label': 'variant' }, e.variants.map((x) => h('option', { selected: x === p.v }, x)));
  el.append(...[h('span', { class: 'muted small' }, `One member's trajectory (0 … ${e.runs - 1}):`), ' member ', k, ' of ', v,
    button('btn', { id: 'open-member', onclick: () => openMember(run, k.value.trim(), v.value) }, 'Open member'),
    m?.run ? [h('a', { class: 'btn', href: api.csvUrl(run.id, m.q), download: `backstep-${shortId(run.id)}-${m.v}-${m.k}.csv`, title: "This member's trajectory as CSV" }, '⬇ Member CSV'),
      button('btn', { onclick: () => { run.member = null; drawBands(run); renderPicker(run); updateStatus(run); } }, 'Back to bands')] : [],
    m && !m.run && !err ? h('span', { class: 'muted' }, ' running it again…') : '',
    err ? h('span', { class: 'error' }, ` ${err}`) : ''].flat());
}

/** Re-run member k of variant v (GET …/trajectory?member=k&variant=v) into the five single-run plots. */
async function openMember(run, k, v) {
  const m = { k, v, q: `member=${encodeURIComponent(k)}&variant=${encodeURIComponent(v)}` };
  run.member = run.pick = m;
  renderPicker(run);
  try {
    const tr = await api.trajectory(run.id, m.q);
    if (S.run !== run || run.member !== m) return;
    const over = ((run.spec.compare || []).find((c) => c.name === v) || {}).overrides;
    m.run = setTraj({ id: run.id, label: `${run.label} · ${v} member ${k}`, spec: v === 'base' ? run.spec : applyPatch(run.spec, over || {}), final: true }, tr);
    board.setRuns([m.run]);
    renderPicker(run);
  } catch (e) {
    if (run.member !== m) return;
    run.member = null;
    drawBands(run);
    renderPicker(run, e.message);
  }
  updateStatus(run);
}

function drawBands(run) {
  if (S.run !== run || run.member) return;
  if (run.stats?.bands) { board.setRuns([bandRun(run)]); return; }
  board.destroy();
  $('#plots').append(h('div', { class: 'card empty' }, run.final ? 'This ensemble has no bands.' : 'The statistics fill in as members finish; the bands of y − y_d, x_i and u appear at the end.'));
}

function setRunHeader(run) {
  const title = $('#run-title');
  const actions = $('#run-actions');
  actions.replaceChildren();
  if (!run) { title.textContent = 'No run yet'; renderPicker(null); return; }
  title.replaceChildren(h('span', null, run.label), h('span', { class: 'muted small' }, ` ${timeAgo(run.job.created_at)}`));
  const link = `${location.origin}${location.pathname}#/jobs/${run.id}`;
  actions.append(run.ens
    ? button('btn', { onclick: () => downloadJSON(`backstep-statistics-${shortId(run.id)}.json`, run.stats, 1) }, '⬇ Statistics JSON')
    : h('a', { class: 'btn', href: api.csvUrl(run.id), download: `backstep-${shortId(run.id)}.csv`, title: 'Trajectory as CSV (every sample, every column)' }, '⬇ CSV'),
    button('btn', { title: 'The full resolved spec as JSON', onclick: () => downloadJSON(`backstep-spec-${shortId(run.id)}.json`, run.spec || run.job.spec, 2) }, '⬇ Spec JSON'),
    h('a', { class: 'btn', href: `#/jobs/${run.id}`, id: 'permalink', title: 'Link that reopens this run' }, 'Link'),
    button('btn', { title: 'Copy the run link', onclick: (ev) => copyText(link, ev.currentTarget) }, 'Copy link'),
  );
  const prev = !run.ens && S.history.find((j) => j.id !== run.id && FINISHED.has(j.status) && !j.ensemble);
  if (prev) actions.append(h('a', { class: 'btn', href: `#/compare/${prev.id},${run.id}`, title: 'Overlay this run with the previous one' }, `Compare with #${shortId(prev.id)}`));
  if (!run.final) actions.append(button('btn danger', { onclick: () => api.cancel(run.id).catch((e) => showGeneral(e.message)) }, '■ Cancel'));
}

async function copyText(text, btn) {
  try { await navigator.clipboard.writeText(text); btn.textContent = 'Copied ✔'; } catch { window.prompt('Copy this link:', text); }
  setTimeout(() => { btn.textContent = 'Copy link'; }, 1500);
}

function renderBanner(run) {
  const b = $('#banner');
  const early = run?.final && (EARLY.has(run.status) || run.summary?.ended_at);
  const sv = run?.final && run.summary?.state_violation;
  b.hidden = !early && !sv;
  b.className = early ? 'banner bad' : 'banner warn';
  b.replaceChildren(...(early ? [h('strong', null, `Run ended early: ${words(run.status)}`), ' — ', endedText(run.summary?.ended_at, run.error)] : []),
    sv ? h('div', null, `⚠ State constraint violated: |x${sub(sv.channel)}| reached ${fmt(sv.value)} ≥ kc${sub(sv.channel)} = ${fmt(sv.bound)} at t = ${fmt(sv.time)} s, outside for ${fmt(sv.duration)} s.`) : '');
}

function renderSummaryBox(run) {
  const box = $('#summary');
  const muted = (text) => h('p', { class: 'muted' }, text);
  box.hidden = !run;
  box.replaceChildren(...(!run ? [] : run.ens ? [h('h2', null, 'Ensemble statistics'), ...(run.stats
    ? [renderStatistics(run.stats, run.job.ensemble.variants), h('h2', null, 'Paired differences'), renderDifferences(run.stats)]
    : [muted('The statistics appear as members finish.')])]
    : [h('h2', null, 'Summary'), run.summary ? renderSummary(run.summary, run.spec) : muted(run.final ? 'This run has no summary.' : 'The metrics appear when the run ends.')]));
}

// ---- history and comparison -------------------------------------------------------------

async function loadHistory() {
  try {
    const res = await api.jobs(S.historyLimit || 50, 0);
    S.history = res.jobs || [];
    S.total = res.total ?? S.history.length;
  } catch (e) {
    $('#history-body').replaceChildren(h('p', { class: 'muted' }, `Could not load the run history: ${e.message}`));
    return;
  }
  renderHistoryBox();
  if (S.run) setRunHeader(S.run);
  clearTimeout(S.historyTimer);
  if (S.history.some((j) => !FINISHED.has(j.status))) S.historyTimer = setTimeout(loadHistory, 3000);
}

function renderHistoryBox() {
  for (const id of [...S.selected]) if (!S.history.some((j) => j.id === id)) S.selected.delete(id);
  const onToggle = (id, on) => { if (on) S.selected.add(id); else S.selected.delete(id); updateCompareButton(); };
  $('#history-body').replaceChildren(renderHistory(S.history, S.selected, onToggle, S.run?.id));
  if (S.total > S.history.length) {
    $('#history-body').append(button('btn', { onclick: () => { S.historyLimit = (S.historyLimit || 50) + 50; loadHistory(); } }, `Show more (${S.total - S.history.length} older)`));
  }
  $('#history-count').textContent = `${S.history.length}${S.total > S.history.length ? ` of ${S.total}` : ''}`;
  updateCompareButton();
}

function updateCompareButton() {
  const btn = $('#compare-btn');
  btn.disabled = S.selected.size < 2;
  btn.textContent = `Overlay selected (${S.selected.size})`;
}

async function openCompare(ids) {
  closeStream();
  document.body.dataset.view = 'compare';
  S.run = null;
  renderPicker(null);
  $('#banner').hidden = true;
  $('#run-title').textContent = `Comparing ${ids.length} runs`;
  $('#run-actions').replaceChildren(h('a', { class: 'btn', href: `#/compare/${ids.join(',')}` }, 'Link to this comparison'));
  $('#status-line').textContent = 'Loading runs…';
  progress(0);
  let runs;
  try {
    runs = await Promise.all(ids.map(async (id) => {
      const [job, tr] = await Promise.all([api.job(id), api.trajectory(id)]);
      return setTraj({ ...newRun(job), final: true }, tr);
    }));
  } catch (e) {
    $('#status-line').textContent = `Could not load the runs: ${e.message}`;
    return;
  }
  S.compare = runs;
  const onePreset = new Set(runs.map((r) => r.job.preset)).size === 1;
  runs.forEach((r, i) => {
    r.color = color(i);
    if (onePreset) r.label = r.label.replace(/^\S+ /, ''); // the preset is in the title already
  });
  if (onePreset) $('#run-title').textContent = `Comparing ${ids.length} runs of ${runs[0].job.preset || 'a custom spec'}`;
  $('#status-line').replaceChildren(...runs.flatMap((r, i) => [h('span', { class: 'swatch', style: `background:${r.color}` }), ` ${r.label} `, badge(r.status), i < runs.length - 1 ? '  ·  ' : '']));
  progress(1, 'done');
  board.setRuns(runs);
  const box = $('#summary');
  box.hidden = false;
  box.replaceChildren(h('h2', null, 'Metrics side by side'), renderCompareTable(runs));
  for (const id of ids) S.selected.add(id);
  renderHistoryBox();
}

// ---- routing -----------------------------------------------------------------------------

function route() {
  const hash = location.hash;
  let m = hash.match(/^#\/jobs\/([^/?#]+)/);
  const q = new URLSearchParams(location.search);
  if (!m && q.get('job')) m = [null, q.get('job')];
  if (m) return openJob(decodeURIComponent(m[1]));
  const c = hash.match(/^#\/compare\/([^/?#]+)/);
  if (c) return openCompare(decodeURIComponent(c[1]).split(',').filter(Boolean));
  closeStream();
  S.run = null;
  S.compare = null;
  document.body.dataset.view = 'idle';
  setRunHeader(null);
  $('#banner').hidden = true;
  $('#status-line').textContent = 'Pick a preset, change a gain if you like, and press Run. Drag on a plot to zoom, double-click to reset.';
  progress(0);
  board.destroy();
  board.runs = [];
  $('#plots').append($('#tpl-empty').content.cloneNode(true));
  renderSummaryBox(null);
  return undefined;
}

// ---- start -------------------------------------------------------------------------------

async function main() {
  $('#preset').onchange = (ev) => choosePreset(ev.target.value);
  $('#reset').onclick = () => choosePreset(S.presetName);
  $('#json').oninput = onJsonInput;
  $('#json').onblur = syncJson;
  $('#run').onclick = runJob;
  $('#compare-btn').onclick = () => { location.hash = `#/compare/${[...S.selected].join(',')}`; };
  $('#history-refresh').onclick = loadHistory;
  $('#big').checked = big;
  $('#big').onchange = (ev) => {
    const on = (board.big = ev.target.checked);
    document.body.classList.toggle('big', on);
    localStorage.setItem('backstep.big', on ? '1' : '0');
    if (board.runs.length) board.setRuns(board.runs);
  };
  const setCfg = (hidden) => {
    document.body.classList.toggle('cfg-hidden', hidden);
    $('#cfg-toggle').textContent = hidden ? 'Show config' : 'Hide config';
    localStorage.setItem('backstep.cfgHidden', hidden ? '1' : '0');
  };
  setCfg(localStorage.getItem('backstep.cfgHidden') === '1');
  $('#cfg-toggle').onclick = () => setCfg(!document.body.classList.contains('cfg-hidden'));
  document.addEventListener('keydown', (ev) => { if ((ev.ctrlKey || ev.metaKey) && ev.key === 'Enter') { ev.preventDefault(); runJob(); } });
  window.addEventListener('hashchange', route);

  await loadPresets();
  const routed = /^#\/jobs\//.test(location.hash) || new URLSearchParams(location.search).get('job');
  const pickFirst = async () => {
    const first = S.presets.find((p) => p.name === 'example1') || S.presets[0];
    if (first) await choosePreset(first.name); else setSpec({});
  };
  if (!routed) await pickFirst();
  await loadHistory();
  await route();
  if (!S.spec) await pickFirst();
  window.__backstep.ready = true;
  document.body.dataset.ready = '1';
}

main();

