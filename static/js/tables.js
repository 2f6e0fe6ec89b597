// Summary table (SPEC 2.6 / wire.md), side-by-side comparison and the run history.
import { element, fmt, sub, shortId, timeAgo, words, badge, getPath } from './util.js';
import { constants, isFinal, isConv, isDesign, endsEarly, kinds } from './api.js';
import { noteOf } from './notes.js';
import { changesText, changesTitle } from './lab.js';

/** Display labels of the summary fields; their help, units and order are the service's. */
const LABELS = {
  output_index: 'Output index Σ(y − y_d)²', control_effort_index: 'Control effort Σu²', ise: 'ISE', iae: 'IAE',
  settling_time: 'Settling time', max_abs_z: 'max |z_i|', min_barrier_margin: 'min (kb_i − |z_i|)', max_abs_x: 'max |x_i|',
  max_abs_alpha: 'max |α_(i−1)|', alpha_bound: 'bound kc_i − kb_i', state_violation: 'State violation', ended_at: 'Ended early',
  steps: 'Steps', samples: 'Samples', wall_ms: 'Wall time', warnings: 'Warnings',
  settled: 'Settled', max_blf: 'max V (barrier Lyapunov fn.)', min_control_gain: 'min control gain ∂fₙ/∂u', min_control_gain_time: 'Time of min control gain',
  end_time: 'End time', state_violation_time: 'First violation time', state_violation_duration: 'Time outside kc',
};
const SYMBOL = { z: 'z', x: 'x', alpha: 'α' };

/** Metrics in display order: key, label, help, unit or per-channel naming, lower-is-better. */
export function metrics() {
  return [...constants.metrics, ...constants.ensemble_metrics].map((m) => [m.name, LABELS[m.name] || m.name, m.description,
    m.per_channel ? (i) => `${SYMBOL[m.per_channel] || m.per_channel}${sub(i + 1)}` : m.unit, m.better ? m.better === 'lower' : null]);
}

export function endedText(e, error) {
  if (!e) return error || 'no details';
  const [sym, bnd] = e.reason === 'barrier_crossed' ? ['z', 'kb'] : ['x', 'kc'];
  const ch = e.channel != null ? sub(e.channel) : '';
  let s = `${words(e.reason)} at t = ${fmt(e.time, 5)} s`;
  if (ch) s += ` on ${sym}${ch}`;
  if (e.value != null && e.bound != null) s += `: |${sym}${ch}| = ${fmt(Math.abs(e.value), 5)} ≥ ${bnd}${ch} = ${fmt(e.bound, 5)}`;
  else if (e.value != null) s += ` (value ${fmt(e.value, 5)})`;
  return error ? `${s}. ${error}` : s;
}

const violationText = (v) => (v ? `x${sub(v.channel)} at t = ${fmt(v.time)} s: |x| = ${fmt(Math.abs(v.value))} ≥ kc = ${fmt(v.bound)}, outside ${fmt(v.duration)} s` : 'none');

function cellValue(key, v, per, sm) {
  if (key === 'settling_time' && (v == null || sm.settled === false)) return element('span', { class: 'flag' }, 'not settled');
  if (key === 'settled' && v === false) return element('span', { class: 'flag' }, 'no');
  if (key === 'min_control_gain') {
    return v == null ? 'not derivable for this drift' : [`${fmt(v, 6)} at t = ${fmt(sm.min_control_gain_time, 5)} s`,
      v <= 0 ? element('div', { class: 'flag' }, '⚠ ≤ 0: Assumption 1 (a positive control gain) fails here') : ''];
  }
  if (key === 'state_violation') return violationText(v);
  if (key === 'ended_at') return v ? endedText(v) : 'no (ran to t_end)';
  if (key === 'warnings') return Array.isArray(v) && v.length ? element('ul', { class: 'tight' }, v.map((w) => element('li', null, w.path ? element('code', null, w.path) : null, ' ', w.message))) : 'none';
  if (Array.isArray(v)) {
    return v.length ? element('span', { class: 'chans' }, v.map((x, i) => element('span', { class: 'chan' }, element('span', { class: 'muted' }, typeof per === 'function' ? per(i) : `[${i}]`), ' ', fmt(x, 5)))) : '—';
  }
  if (v && typeof v === 'object') return element('code', null, JSON.stringify(v));
  return `${fmt(v, 6)}${typeof per === 'string' && v != null ? ` ${per}` : ''}`;
}

/** One row per metric; every key of the summary appears (unknown ones at the end). */
export function renderSummary(summary, spec) {
  const METRICS = metrics();
  const keys = METRICS.map((m) => m[0]);
  const rows = [...METRICS.filter((m) => m[0] in summary), ...Object.keys(summary).filter((k) => !keys.includes(k)).map((k) => [k, k])]
    .map(([key, label, help, per]) => element('tr', { dataset: { metric: key, value: JSON.stringify(summary[key]) }, class: key === 'min_control_gain' && summary[key] <= 0 && summary[key] != null ? 'flagged' : null },
      element('th', { title: help }, label, help ? element('div', { class: 'help' }, help) : null),
      element('td', null, cellValue(key, summary[key], per, summary))));
  const kb = spec?.controller?.kb;
  const kc = spec?.constraints?.kc;
  const list = (a) => (a || []).map((x) => fmt(x)).join(', ');
  return element('div', null, element('table', { class: 'metrics', id: 'summary-table' }, element('tbody', null, rows)),
    kb || kc ? element('p', { class: 'muted small' }, `Bounds: kb = (${list(kb)}), kc = (${list(kc)}).`) : null);
}

/** Flatten numbers of a summary for side-by-side: [{key, label, lower}] and value getters. */
function flatRows(runs) {
  const rows = [];
  for (const [key, label, help, per, lower] of metrics()) {
    if (key === 'warnings') continue;
    const vals = runs.map((r) => r.summary?.[key]);
    if (vals.every((v) => v === undefined)) continue;
    if (vals.some(Array.isArray)) {
      const len = Math.max(...vals.map((v) => (Array.isArray(v) ? v.length : 0)));
      for (let i = 0; i < len; i++) {
        rows.push({ key: `${key}[${i}]`, label: `${label} · ${typeof per === 'function' ? per(i) : i}`, help, lower, vals: vals.map((v) => (Array.isArray(v) ? v[i] : undefined)) });
      }
    } else if (key === 'state_violation' || key === 'ended_at') {
      rows.push({ key, label, help, vals: vals.map((v) => (key === 'ended_at' ? (v ? endedText(v) : 'no') : violationText(v))), text: true });
    } else rows.push({ key, label, help, lower, vals, unit: typeof per === 'string' ? per : '' });
  }
  return rows;
}

/** What differs between the runs' specs, as dotted paths. */
function specDiff(runs) {
  const flat = (o, p = '', out = {}) => {
    if (o && typeof o === 'object') for (const [k, v] of Object.entries(o)) flat(v, Array.isArray(o) ? `${p}[${k}]` : p ? `${p}.${k}` : k, out);
    else out[p] = o;
    return out;
  };
  const flats = runs.map((r) => flat(r.spec || {}));
  const keys = new Set(flats.flatMap((f) => Object.keys(f)));
  return [...keys].filter((k) => new Set(flats.map((f) => JSON.stringify(f[k]))).size > 1).sort();
}

export function renderCompareTable(runs) {
  const head = element('tr', null, element('th', null, 'Metric'), runs.map((r) => element('th', { class: 'run-col' },
    element('span', { class: 'swatch', style: `background:${r.color}` }), element('a', { href: `#/jobs/${r.id}` }, r.label),
    element('div', { class: 'muted small' }, words(r.status)))),
  runs.length === 2 ? element('th', { title: 'second minus first' }, 'Δ (2nd − 1st)') : null);
  const body = [];
  const diffs = specDiff(runs);
  for (const p of diffs.slice(0, 12)) {
    body.push(element('tr', { class: 'spec-diff' }, element('th', null, element('code', null, p)), runs.map((r) => {
      const v = getPath(r.spec, p);
      return element('td', null, typeof v === 'number' ? fmt(v, 6) : JSON.stringify(v));
    }), runs.length === 2 ? element('td') : null));
  }
  for (const row of flatRows(runs)) {
    const nums = row.vals.filter((v) => typeof v === 'number');
    const best = row.lower != null && nums.length > 1 ? (row.lower ? Math.min(...nums) : Math.max(...nums)) : null;
    const cells = row.vals.map((v) => element('td', { class: best != null && v === best ? 'best' : null, dataset: { value: JSON.stringify(v ?? null) } },
      row.text ? v : v == null ? (row.key === 'settling_time' ? 'not settled' : '—') : `${fmt(v, 6)}${row.unit ? ` ${row.unit}` : ''}`));
    const [a, b] = row.vals;
    const delta = runs.length === 2 && element('td', { class: 'delta' }, typeof a === 'number' && typeof b === 'number'
      ? `${b - a >= 0 ? '+' : ''}${fmt(b - a, 4)}${a !== 0 ? ` (${(((b - a) / Math.abs(a)) * 100).toFixed(1)}%)` : ''}` : '');
    body.push(element('tr', { dataset: { metric: row.key } }, element('th', { title: row.help }, row.label), cells, delta));
  }
  return element('div', { class: 'table-wrap', tabindex: 0, role: 'region', 'aria-label': 'table' },
    element('p', { class: 'muted small' }, diffs.length ? `Rows in italics are the spec fields that differ${diffs.length > 12 ? ` (first 12 of ${diffs.length})` : ''}` : 'The specs are identical', '; bold marks the better value.'),
    element('table', { class: 'metrics compare', id: 'compare-table' }, element('thead', null, head), element('tbody', null, body)));
}

// The history rows by job id and what they show: a reload rebuilds only the changed ones.
const rowCache = new Map();
let toggle = null;

export function renderHistory(jobs, selected, onToggle, currentId) {
  if (!jobs.length) return element('p', { class: 'muted' }, 'No runs yet.');
  toggle = onToggle;
  if (rowCache.size > 1000) rowCache.clear();
  const rows = jobs.map((j) => {
    const b = j.ensemble && j.statistics?.variants?.base;
    const key = JSON.stringify([j.status, j.changes, j.goal, j.summary, j.progress, b, j.convergence?.extrapolated, j.error, kinds.get(j.id), selected.has(j.id), j.id === currentId, noteOf(j.id).name, timeAgo(j.created_at)]);
    const hit = rowCache.get(j.id);
    if (hit?.key === key) return hit.tr;
    const tr = historyRow(j, selected, currentId);
    rowCache.set(j.id, { key, tr });
    return tr;
  });
  return element('div', { class: 'table-wrap', tabindex: 0, role: 'region', 'aria-label': 'table' }, element('table', { class: 'history', id: 'history-table' },
    element('thead', null, element('tr', null, ['', 'run', 'created', 'status', 'preset', 'output idx', 'effort idx', 'settling', 'notes', ''].map((x) => element('th', null, x)))),
    element('tbody', null, rows)));
}

function historyRow(j, selected, currentId) {
  // An ensemble row: its member and variant counts, the base variant's means (x̄).
  const ens = j.ensemble;
  const conv = isConv(j);
  const design = isDesign(j) && kinds.get(j.id);
  const done = isFinal(j.status);
  const b = ens && j.statistics?.variants?.base;
  const s = conv ? j.convergence?.extrapolated || {} : ens ? Object.fromEntries(['output_index', 'control_effort_index', 'settling_time'].map((k) => [k, b?.[k]?.mean])) : j.summary || {};
  const pb = b?.p_barrier_crossed;
  const pr = j.progress || {};
  // A run that ended early has indices over [0, its end] only: no rank against full runs,
  // so they show as "—" with the failure beside them (the partial value in the tooltip).
  const early = !ens && !conv && !design && (endsEarly(j.status) || s.ended_at);
  const cb = element('input', { type: 'checkbox', checked: selected.has(j.id), disabled: !done || !!ens || conv || !!design, title: 'Select for overlay', 'aria-label': `select ${j.id}` });
  cb.onchange = () => toggle(j.id, cb.checked);
  const k = ens && ens.variants.length;
  const x = conv ? (j.convergence ? 'lim ' : '') : b ? 'x̄ ' : '';
  return element('tr', { dataset: { job: j.id }, class: j.id === currentId ? 'current' : null },
    element('td', null, cb),
    element('td', null, element('a', { href: `#/jobs/${j.id}` }, `#${shortId(j.id)}`)),
    element('td', { class: 'muted' }, timeAgo(j.created_at)),
    element('td', null, badge(j.status), done ? '' : ens || conv || design ? element('span', { class: 'members' }, ` ${pr.runs_done || 0}/${pr.runs || ens?.runs} ${conv || design ? 'runs' : 'members'}`) : pr.t_end ? ` ${Math.round((100 * pr.t) / pr.t_end)}%` : ''),
    element('td', null, noteOf(j.id).name ? element('strong', { class: 'run-name' }, `“${noteOf(j.id).name}” `) : null, j.preset || element('span', { class: 'muted' }, 'custom'),
      changesText(j) ? element('span', { class: 'changes', title: changesTitle(j) }, ` ${changesText(j)}`) : null,
      j.goal?.graded ? element('span', { class: `badge ${j.goal.passed ? 'ok' : 'bad'}`, title: 'the exercise\'s goal' }, j.goal.passed ? ' ✔ passed' : ' ✘ not met') : null, ens ? element('span', { class: 'badge ens', title: ens.variants.join(', ') }, `ensemble ×${ens.runs}${k > 1 ? ` · ${k} variants` : ''}`) : null,
      design ? element('span', { class: 'badge ens design' }, design === 'sweep' ? 'sweep' : 'tuning')
        : conv ? element('span', { class: 'badge ens conv', title: 'lim: the extrapolated limits' }, 'convergence') : null),
    // A run that ended early has indices over [0, t_end of its own]: no rank against full runs.
    ...['output_index', 'control_effort_index'].map((k) => element('td', { class: 'num', title: early && s[k] != null ? `ended early${s.ended_at ? ` at t = ${fmt(s.ended_at.time)} s` : ''}: the index covers only that part (${fmt(s[k])})` : null }, early || design ? '—' : [x, fmt(s[k])])),
    element('td', { class: 'num' }, early || design ? '—' : s.settling_time != null ? `${fmt(s.settling_time)} s` : j.summary || b ? 'not settled' : '—'),
    element('td', { class: early ? 'flag' : null }, pb ? `P(barrier crossed) ${pb.k}/${pb.n}` : s.ended_at ? `${words(s.ended_at.reason)} @ ${fmt(s.ended_at.time)} s` : s.state_violation ? `x${sub(s.state_violation.channel)} > kc @ ${fmt(s.state_violation.time)} s` : early ? (j.error ? `${words(j.status)}: ${j.error}` : words(j.status)) : ''),
    element('td', null, done && !ens && !conv && !design ? element('a', { href: `/api/jobs/${j.id}/trajectory?format=csv`, download: `backstep-${shortId(j.id)}.csv` }, 'CSV') : ''));
}
