// The run view: one job (a single run, an ensemble or a convergence study) from its URL,
// streamed while it runs or loaded when it has ended, with its header, progress, banner,
// summary and member picker.
import { element, button, $, fmt, clone, applyPatch, download, downloadJSON, shortId, timeAgo, sub, badge, getPath, words } from './util.js';
import { api, isFinal, endsEarly, isConv, isDesign } from './api.js';
import { renderSummary, endedText } from './tables.js';
import { bandRun, renderStatistics, renderDifferences } from './ensemble.js';
import { renderConvergence, errorPlot } from './convergence.js';
import { renderSweep, renderTune, sweepCsv, tuneCsv, tuneEnd, sweepEnd } from './sweep.js';
import { state, board } from './state.js';
import { jobHash, compareHash } from './routing.js';
import { choosePreset, setSpec } from './editor.js';
import { showGeneral } from './validation.js';
import { follow, closeStream } from './stream.js';
import { explainEnd } from './explain.js';
import { noteOf, setNote } from './notes.js';
import { levelsCsv } from './convergence.js';
import { decimate } from './decimate.js';
import { changesText, changesTitle, gradeBox, plantKey } from './lab.js';
import { loadHistory, renderComparePicker } from './history.js';
import { schedulePreview } from './preview.js';


// In the ensemble view: pick one member of one variant and plot its own trajectory.
let picker = $('#runbar').appendChild(element('div'));

function runLabel(job) {
  const beta = getPath(job.spec, 'controller.beta');
  const ensemble = job.ensemble;
  const variants = ensemble && ensemble.variants.length;
  const levels = getPath(job.spec, 'convergence.levels');
  const members = getPath(job.spec, 'ensemble.runs');
  const name = noteOf(job.id).name;
  const sw = job.spec?.sweep;
  const study = sw ? ` · sweep of ${sw.axes.map((a) => a.path).join(' × ')}` : job.spec?.tune ? ` · tuning ${job.spec.tune.parameters.map((p) => p.path).join(', ')}` : '';
  // A name the user gave wins; else what the run changed against its preset (SPEC 6.6).
  const changed = name || (!job.preset && (job.changes || []).some((c) => c.path.startsWith('plant'))) ? '' : changesText(job);
  const what = changed ? ` ${changed}` : job.changes && !name ? ' (as given)' : typeof beta === 'number' && !job.changes ? ` β=${fmt(beta, 4)}` : '';
  const plantChanged = (job.changes || []).some((c) => c.path.startsWith('plant'));
  return `${name ? `“${name}” · ` : ''}${job.preset || (!plantChanged && job.changes_against) || 'custom'} #${shortId(job.id)}${what}${ensemble ? ` · ensemble ×${ensemble.runs}${variants > 1 ? `, ${variants} variants` : ''}` : ''}${levels ? ` · convergence L = ${levels}${members > 1 ? `, ${members} members` : ''}` : ''}${study}`;
}

export function newRun(job) {
  return {
    id: job.id, job, label: runLabel(job), spec: job.spec || null, status: job.status,
    names: null, cols: { t: [] }, samples: 0, summary: job.summary || null, final: isFinal(job.status),
    error: job.error || null, ens: !!job.ensemble, design: isDesign(job), stats: job.statistics || null, conv: isConv(job), convergence: job.convergence || null,
  };
}

/** A trajectory answer into a run's columns. */
export function setTraj(run, tr) {
  run.names = tr.names || Object.keys(tr.columns);
  run.cols = tr.columns;
  run.samples = (tr.columns.t || []).length;
  return run;
}

export async function openJob(id) {
  closeStream();
  state.compare = null;
  document.body.dataset.view = 'run';
  let job;
  try {
    job = state.submittedJob?.id === id ? state.submittedJob : await api.job(id);
  } catch (e) {
    setRunHeader(null);
    $('#status-line').textContent = e.status === 404 ? `No job with id ${id} on this server.` : `Could not load job ${id}: ${e.message}`;
    return;
  }
  const own = state.submittedId === id;
  state.submittedJob = null;
  if (!own && job.spec) {
    // Reopened from a URL or the history: show its configuration so it can be tweaked and rerun.
    await choosePreset(job.preset, { keepSpec: true });
    setSpec(clone(job.spec));
  }
  const run = newRun(job);
  if (!run.ens && !run.conv && !run.design) run.ghost = ghostOf(state.run, job);
  state.run = run;
  renderPicker(run);
  setRunHeader(run);
  renderBanner(run);
  renderSummaryBox(run);
  // A single run, running or ended, comes over the websocket in binary frames: far smaller
  // and quicker to read than the JSON trajectory.
  // A sweep or a tuning run has no trajectory: its view is in the summary box.
  if (run.design) { board.destroy(); board.runs = []; if (!run.final) stream(run); } else if (run.ens || run.conv) { redraw(run); if (!run.final) stream(run); } else {
    // The plots are made, or taken again, once the stream's hello names the columns.
    run.final = false; board.wait(); stream(run);
  }
  updateStatus(run);
}


/**
 * The ghost of a new single run (issue 22, as Simulink's Data Inspector keeps the last run):
 * the run this page showed before it, if it was a single run of the same plant, its columns
 * min/max-decimated once to 1000 buckets (the drawn extremes are its true extremes). The same
 * run opened again keeps its ghost.
 */
function ghostOf(prev, job) {
  if (!prev) return null;
  if (prev.id === job.id) return prev.ghost || null;
  if (prev.ens || prev.conv || prev.design || prev.member || !prev.job || prev.samples < 2 || plantKey(prev.job) !== plantKey(job)) return null;
  const names = (prev.names || Object.keys(prev.cols)).filter((n) => n !== 't' && n !== 'yd' && prev.cols[n]?.length);
  const d = decimate([prev.cols.t, ...names.map((n) => prev.cols[n])], 0, prev.samples, 1000);
  const cols = Object.fromEntries(names.map((n, i) => [n, d[i + 1]]));
  const ext = Object.fromEntries(names.map((n) => {
    let lo = Infinity;
    let hi = -Infinity;
    for (const v of cols[n]) if (v != null && Number.isFinite(v)) { lo = Math.min(lo, v); hi = Math.max(hi, v); }
    return [n, lo <= hi ? [lo, hi] : []];
  }));
  return { id: prev.id, label: prev.label, t: d[0], cols, ext };
}

function stream(run) {
  follow(run, {
    reset: () => board.setRuns([run]),
    data: () => { if (!run.ens && !run.conv && !run.design) board.dirty(); scheduleStatus(run); },
    stats: () => (isDesign(run.job) ? refreshDesign(run) : renderSummaryBox(run)),
    tune: () => scheduleTune(run),
    final: () => finishRun(run),
    text: (msg) => { if (msg == null) updateStatus(run); else $('#status-line').textContent = msg; },
  });
}

/** The run's grade against its exercise's goal, under its title (SPEC 6.6). */
function showGrade(run) {
  $('#grade')?.remove();
  const box = gradeBox(run.job.goal || run.goal);
  if (box) $('#run-title').after(box);
}

function finishRun(run) {
  closeStream();
  if (run.ens || run.conv) redraw(run); else if (!run.design) board.redrawAll();
  // The rest in tasks of their own, so that the end of a large run is no long task; the
  // board is busy() until the last.
  const steps = [() => { setRunHeader(run); updateStatus(run); renderBanner(run); }, () => renderSummaryBox(run), () => ended(run)];
  board.later++;
  const next = () => {
    if (state.run === run) steps.shift()();
    if (steps.length && state.run === run) setTimeout(next, 0); else board.later--;
  };
  setTimeout(next, 0);
}

function ended(run) {
  loadHistory();
  // The job object after the end carries the authoritative summary and timestamps.
  api.job(run.id).then((job) => {
    if (state.run !== run) return;
    // Most often the job says what the final frame said: nothing to render again.
    const same = job.status === run.status && (job.error ?? null) === (run.error ?? null) && JSON.stringify(job.summary) === JSON.stringify(run.summary);
    run.job = job;
    if (job.summary) run.summary = job.summary;
    showGrade(run);
    if (same && !run.design && !run.ens && !run.conv) return;
    if (run.design) { setRunHeader(run); updateStatus(run); }
    if (run.ens && job.statistics && !run.stats?.bands) { run.stats = job.statistics; drawBands(run); }
    if (run.conv && job.convergence && !run.convergence) { run.convergence = job.convergence; drawConv(run); }
    renderSummaryBox(run);
    renderBanner(run);
    board.dirty();
  }).catch(() => {});
}

// The status line follows the stream four times a second: each update is a layout, in a
// frame that draws no chart.
let statusPending = false;
function scheduleStatus(run) {
  if (statusPending) return;
  statusPending = true;
  setTimeout(() => board.inFrame(() => { statusPending = false; updateStatus(run); }), 250);
}

function updateStatus(run) {
  if (!run) return;
  const tEnd = run.spec?.sim?.t_end;
  const t = run.cols.t?.at(-1) ?? 0;
  // An ensemble counts members done; a single run its simulated time.
  const counted = run.ensemble || {};
  const all = counted.runs || run.job.ensemble?.runs || run.job.progress?.runs || 1;
  const done = counted.done ?? run.job.progress?.runs_done ?? run.stats?.runs ?? 0;
  // A finished study's bar is full (a tuning run may stop before its budget: the status says why).
  const tune = run.job.tune;
  progress(run.design && run.final ? 1 : tune?.budget ? Math.min(1, tune.evaluations.length / tune.budget) : run.ens || run.conv || run.design ? done / all : run.final && !run.summary?.ended_at ? 1 : tEnd ? Math.min(1, t / tEnd) : 0,
    run.final ? (endsEarly(run.status) ? 'early' : 'done') : 'live');
  const parts = [badge(run.status)];
  const member = run.member?.run;
  if (run.design) {
    parts.push(run.final ? '' : element('span', { id: 'members' }, ` ${done} / ${all} member runs done`), run.job.sweep && !run.final ? ` · ${run.job.sweep.points.length} of ${run.job.sweep.requested_points} points` : '',
      tune && !run.final ? element('span', { id: 'evaluations' }, ` · ${tune.evaluations.length} of ${tune.budget} evaluations`) : '');
    const why = run.final && (run.job.tune ? tuneEnd(run.job.tune, run.status) : run.job.sweep ? sweepEnd(run.job.sweep, run.status) : '');
    if (why) parts.push(element('span', { id: 'study-why' }, ` · ${why}`));
  }
  else if (run.conv) {
    const members = getPath(run.spec, 'ensemble.runs') || 1;
    parts.push(element('span', { id: 'conv-runs' }, ` ${done} / ${all} runs done`), ` (${members} member${members > 1 ? 's' : ''} × ${all / members} step sizes)`);
  } else if (run.ens) parts.push(element('span', { id: 'members' }, ` ${done} / ${all} members done`), ` · variants: ${run.job.ensemble.variants.join(', ')}`, member ? ` · plotted: ${member.label.replace(/.* · /, '')}, ${member.samples} samples` : '');
  else parts.push(` t = ${t.toFixed(2)}${tEnd ? ` / ${fmt(tEnd)}` : ''} s · ${run.samples} samples`);
  if (run.final && run.summary?.wall_ms != null) parts.push(` · simulated in ${fmt(run.summary.wall_ms, 3)} ms`);
  $('#status-line').replaceChildren(...parts);
}

export function progress(frac, cls = '') {
  const fill = $('#progress-fill');
  fill.style.width = `${frac * 100}%`;
  fill.className = cls;
  $('#progress').setAttribute('aria-valuenow', Math.round(frac * 100));
}

export function renderPicker(run, err) {
  const box = element('div', { id: 'member-pick', hidden: true });
  picker.replaceWith(box);
  picker = box;
  if (!run?.ens) return;
  box.hidden = false;
  const ensemble = run.job.ensemble;
  const shown = run.member;
  const asked = run.pick || {}; // the last member asked for, shown or not
  const index = element('input', { type: 'number', class: 'in', id: 'member-k', min: 0, max: ensemble.runs - 1, value: asked.k ?? 0, 'aria-label': 'member index' });
  const variant = element('select', { id: 'member-variant', 'aria-label': 'variant' }, ensemble.variants.map((name) => element('option', { selected: name === asked.v }, name)));
  box.append(...[element('span', { class: 'muted small' }, `One member's trajectory (0 … ${ensemble.runs - 1}):`), ' member ', index, ' of ', variant,
    button('btn', { id: 'open-member', onclick: () => openMember(run, index.value.trim(), variant.value) }, 'Open member'),
    shown?.run ? [element('a', { class: 'btn', href: api.csvUrl(run.id, shown.q), download: `backstep-${shortId(run.id)}-${shown.v}-${shown.k}.csv`, title: "This member's trajectory as CSV" }, '⬇ Member CSV'),
      button('btn', { onclick: () => { run.member = null; drawBands(run); renderPicker(run); updateStatus(run); } }, 'Back to bands')] : [],
    shown && !shown.run && !err ? element('span', { class: 'muted' }, ' running it again…') : '',
    err ? element('span', { class: 'error' }, ` ${err}`) : ''].flat());
}

/** Re-run member k of variant v (GET …/trajectory?member=k&variant=v) into the five single-run plots. */
async function openMember(run, k, v) {
  const m = { k, v, q: `member=${encodeURIComponent(k)}&variant=${encodeURIComponent(v)}` };
  run.member = run.pick = m;
  renderPicker(run);
  try {
    const tr = await api.trajectory(run.id, m.q);
    if (state.run !== run || run.member !== m) return;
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

const redraw = (run) => (run.conv ? drawConv(run) : drawBands(run));

export function drawConv(run) {
  if (state.run !== run) return;
  board.destroy();
  board.runs = [];
  if (run.convergence) board.extra = errorPlot($('#plots'), run.convergence, board.big);
  else $('#plots').append(element('div', { class: 'card empty' }, run.final ? 'This study has no result to plot.' : 'The runs go on in the background; the levels table and |M(dt) − M∞| against dt appear when the study ends.'));
}

function drawBands(run) {
  if (state.run !== run || run.member) return;
  if (run.stats?.bands) { board.setRuns([bandRun(run)]); return; }
  board.destroy();
  $('#plots').append(element('div', { class: 'card empty' }, run.final ? 'This ensemble has no bands.' : 'The statistics fill in as members finish; the bands of y − y_d, x_i and u appear at the end.'));
}

export function setRunHeader(run) {
  const title = $('#run-title');
  const actions = $('#run-actions');
  actions.replaceChildren();
  const notes = $('#run-notes');
  notes.hidden = !run;
  if (!run) { title.textContent = 'No run yet'; renderPicker(null); return; }
  const { name, note } = noteOf(run.id);
  const [nameIn, noteIn] = [$('#run-name'), $('#run-note')];
  nameIn.value = name;
  noteIn.value = note;
  nameIn.oninput = noteIn.oninput = () => {
    setNote(run.id, { name: nameIn.value, note: noteIn.value });
    run.label = runLabel(run.job);
    title.firstChild.textContent = run.label;
  };
  nameIn.onchange = () => loadHistory();
  title.replaceChildren(element('span', { title: changesTitle(run.job) || null }, run.label), element('span', { class: 'muted small' }, ` ${timeAgo(run.job.created_at)}`));
  showGrade(run);
  const link = `${location.origin}${location.pathname}${jobHash(run.id)}`;
  const sw = run.job.sweep;
  const tu = run.job.tune;
  actions.append(...[run.design
    ? button('btn', { id: 'design-csv', disabled: !sw && !tu, title: sw ? 'One row per point and variant: means and 95 % intervals' : 'One row per evaluation',
      onclick: () => download(`backstep-${sw ? 'sweep' : 'tuning'}-${shortId(run.id)}.csv`, new Blob([sw ? sweepCsv(sw) : tuneCsv(tu)], { type: 'text/csv' })) }, sw || !tu ? '⬇ Sweep CSV' : '⬇ Tuning CSV')
    : run.conv
    ? [button('btn', { disabled: !run.convergence, onclick: () => downloadJSON(`backstep-convergence-${shortId(run.id)}.json`, run.convergence, 1) }, '⬇ Convergence JSON'),
      button('btn', { disabled: !run.convergence, title: 'The levels table as CSV: dt, steps, every metric, strong error', onclick: () => download(`backstep-convergence-${shortId(run.id)}.csv`, new Blob([levelsCsv(run.convergence)], { type: 'text/csv' })) }, '⬇ Levels CSV')]
    : run.ens
    ? button('btn', { onclick: () => downloadJSON(`backstep-statistics-${shortId(run.id)}.json`, run.stats, 1) }, '⬇ Statistics JSON')
    : element('a', { class: 'btn', href: api.csvUrl(run.id), download: `backstep-${shortId(run.id)}.csv`, title: 'Trajectory as CSV (every sample, every column)' }, '⬇ CSV'),
    button('btn', { title: 'The full resolved spec as JSON', onclick: () => downloadJSON(`backstep-spec-${shortId(run.id)}.json`, run.spec || run.job.spec, 2) }, '⬇ Spec JSON'),
    element('a', { class: 'btn', href: jobHash(run.id), id: 'permalink', title: 'Link that reopens this run' }, 'Link'),
    button('btn', { title: 'Copy the run link', onclick: (ev) => copyText(link, ev.currentTarget) }, 'Copy link'),
  ].flat());
  // The previous run of the same plant under this one, with a switch (board.drawGhost).
  if (run.ghost) {
    const box = element('input', { type: 'checkbox', id: 'ghost-toggle', checked: board.showGhost });
    box.onchange = () => board.setGhost(box.checked);
    actions.append(element('label', { class: 'btn ghost-toggle', title: `The run shown before this one, as a faint trace under it: ${run.ghost.label}` },
      box, ` Previous run #${shortId(run.ghost.id)} as a ghost`));
  }
  // Compare with: the finished single runs of the same plant in the history (history.js).
  actions.append(element('span', { id: 'compare-slot' }));
  renderComparePicker(run);
  if (!run.final) actions.append(button('btn danger', { onclick: () => api.cancel(run.id).catch((e) => showGeneral(e.message)) }, '■ Cancel'));
}

async function copyText(text, btn) {
  try { await navigator.clipboard.writeText(text); btn.textContent = 'Copied ✔'; } catch { window.prompt('Copy this link:', text); }
  setTimeout(() => { btn.textContent = 'Copy link'; }, 1500);
}

function renderBanner(run) {
  const b = $('#banner');
  const early = run?.final && (endsEarly(run.status) || run.summary?.ended_at);
  const sv = run?.final && run.summary?.state_violation;
  b.hidden = !early && !sv;
  b.className = early ? 'banner bad' : 'banner warn';
  const why = early && explainEnd(run.summary, run.spec);
  b.replaceChildren(...(early ? [element('strong', null, `Run ended early: ${words(run.status)}`), ' — ', endedText(run.summary?.ended_at, run.error)] : []),
    why ? element('div', { id: 'explain' }, why) : '',
    sv ? element('div', null, `⚠ State constraint violated: |x${sub(sv.channel)}| reached ${fmt(Math.abs(sv.value))} ≥ kc${sub(sv.channel)} = ${fmt(sv.bound)} at t = ${fmt(sv.time)} s, outside for ${fmt(sv.duration)} s.`) : '');
}

export function renderSummaryBox(run) {
  const box = $('#summary');
  const muted = (text) => element('p', { class: 'muted' }, text);
  box.hidden = !run;
  // A sweep or a tuning run (SPEC 6.5): its points or evaluations so far.
  const design = run?.job?.sweep || run?.job?.tune;
  if (design) {
    const ended = run.final ? run.status : null;
    box.replaceChildren(element('h2', null, run.job.sweep ? 'Sweep' : 'Tuning'), run.job.sweep ? renderSweep(run.job.sweep, (point) => openPoint(run, point), run.spec?.sweep || run.job.spec?.sweep, ended) : renderTune(run.job.tune, ended));
    return;
  }
  box.replaceChildren(...(!run ? [] : run.conv ? [element('h2', null, 'Convergence study'), run.convergence ? renderConvergence(run.convergence, run.spec)
    : muted(run.final ? 'This study has no result.' : 'The levels table, the order and the extrapolated limits appear when the study ends.')] : run.ens ? [element('h2', null, 'Ensemble statistics'), ...(run.stats
    ? [renderStatistics(run.stats, run.job.ensemble.variants), element('h2', null, 'Paired differences'), renderDifferences(run.stats)]
    : [muted('The statistics appear as members finish.')])]
    : [element('h2', null, 'Summary'), run.summary ? renderSummary(run.summary, run.spec) : muted(run.final ? 'This run has no summary.' : 'The metrics appear when the run ends.')]));
}

/** A running tuning run's view again, its evaluations so far from the stream: at most four times a second. */
function scheduleTune(run) {
  if (run.tunePending) return;
  run.tunePending = true;
  setTimeout(() => board.inFrame(() => {
    run.tunePending = false;
    if (state.run !== run || run.final) return;
    renderSummaryBox(run);
    updateStatus(run);
  }), 250);
}

/** A running sweep's points (a tuning run's evaluations) so far, at most once a second. */
function refreshDesign(run) {
  if (run.designPending) return;
  run.designPending = true;
  setTimeout(() => api.job(run.id).then((job) => {
    run.designPending = false;
    if (state.run !== run || run.final) return;
    // A tune's evaluations so far: the stream's may be ahead of this answer (stream.js mergeTune).
    const mine = run.job.tune;
    const tune = mine && !(job.tune?.evaluations.length >= mine.evaluations.length) ? mine : job.tune;
    run.job = { ...run.job, ...job, tune };
    renderSummaryBox(run);
    updateStatus(run);
  }).catch(() => { run.designPending = false; }), 1000);
}

/** Opens a sweep point's runs: its spec (the sweep's values set, no sweep) as an ensemble job
 * on the same paths, which gives the point's statistics again with its members to pick. */
async function openPoint(run, point) {
  const spec = clone(run.job.spec);
  delete spec.sweep;
  for (const [path, value] of Object.entries(point.values)) {
    const parts = path.split('.');
    const last = parts.pop();
    const parent = parts.reduce((o, k) => o[k], spec);
    parent[last] = value;
  }
  const job = await api.submit(spec);
  location.hash = jobHash(job.id);
}

/** The view of a new run: the empty plots and a hint. */
export function showIdle() {
  closeStream();
  state.run = null;
  state.compare = null;
  document.body.dataset.view = 'idle';
  setRunHeader(null);
  $('#banner').hidden = true;
  $('#status-line').textContent = 'Pick a preset, change a gain if you like, and press Run. Drag on a plot to zoom, double-click to reset.';
  progress(0);
  board.destroy();
  board.runs = [];
  $('#plots').append($('#tpl-empty').content.cloneNode(true));
  renderSummaryBox(null);
  schedulePreview();
}
