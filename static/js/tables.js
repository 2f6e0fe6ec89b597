// Summary table (SPEC 2.6 / wire.md), side-by-side comparison and the run history.
import { h, fmt, sub, shortId, timeAgo } from './util.js';
import { FINISHED, REASON } from './api.js';

/** Metrics in display order: key, label, help, per-channel naming, lower-is-better. */
export const METRICS = [
  ['output_index', 'Output index Σ(y − y_d)²', 'Paper eq. (87), summed over samples (tables 1–2)', null, true],
  ['control_effort_index', 'Control effort Σu²', 'Paper eq. (88), summed over samples', null, true],
  ['ise', 'ISE', 'output index × sample_dt', null, true],
  ['iae', 'IAE', 'Σ|y − y_d| × sample_dt', null, true],
  ['settling_time', 'Settling time', 'First time after which |z₁| stays below the settling band', 's', true],
  ['max_abs_z', 'max |z_i|', 'Largest tracking/virtual error per channel (compare with kb_i)', (i) => `z${sub(i + 1)}`, true],
  ['min_barrier_margin', 'min (kb_i − |z_i|)', 'Closest approach to the barrier; ≤ 0 means it was crossed', (i) => `z${sub(i + 1)}`, false],
  ['max_abs_x', 'max |x_i|', 'Largest state per channel (compare with kc_i)', (i) => `x${sub(i + 1)}`, true],
  ['max_abs_alpha', 'max |α_(i−1)|', 'Observed max |α_{i−1}|, i = 2..n; the guarantee needs it below kc_i − kb_i', (i) => `α${sub(i + 1)}`, null],
  ['alpha_bound', 'bound kc_i − kb_i', 'The A_i of SPEC 2.7 that max |α_{i−1}| should stay below', (i) => `i=${i + 2}`, null],
  ['state_violation', 'State violation', 'First time and channel with |x_i| ≥ kc_i, and the time spent outside', null, null],
  ['ended_at', 'Ended early', 'Why and when the run stopped before t_end', null, null],
  ['steps', 'Steps', 'Integration steps taken', null, null],
  ['samples', 'Samples', 'Recorded samples (t = 0 and t_end included)', null, null],
  ['wall_ms', 'Wall time', 'Server compute time', 'ms', null],
  ['warnings', 'Warnings', 'Feasibility warnings (SPEC 2.7)', null, null],
];

export function endedText(e, error) {
  if (!e) return error || 'no details';
  const what = REASON[e.reason] || e.reason;
  const sym = e.reason === 'barrier_crossed' ? 'z' : 'x';
  const bnd = e.reason === 'barrier_crossed' ? 'kb' : 'kc';
  let s = `${what} at t = ${fmt(e.time, 5)} s`;
  if (e.channel != null) s += ` on ${sym}${sub(e.channel)}`;
  if (e.value != null && e.bound != null) s += `: |${sym}${e.channel != null ? sub(e.channel) : ''}| = ${fmt(e.value, 5)} vs ${bnd}${e.channel != null ? sub(e.channel) : ''} = ${fmt(e.bound, 5)}`;
  else if (e.value != null) s += ` (value ${fmt(e.value, 5)})`;
  return error ? `${s}. ${error}` : s;
}

function violationText(v) {
  if (!v) return 'none';
  return `x${sub(v.channel)} at t = ${fmt(v.time)} s: |x| = ${fmt(v.value)} ≥ kc = ${fmt(v.bound)}, outside ${fmt(v.duration)} s`;
}

function cellValue(key, v, perChannel, unit) {
  if (key === 'state_violation') return violationText(v);
  if (key === 'ended_at') return v ? endedText(v) : 'no (ran to t_end)';
  if (key === 'warnings') return Array.isArray(v) && v.length ? h('ul', { class: 'tight' }, v.map((w) => h('li', null, w.path ? h('code', null, w.path) : null, ' ', w.message))) : 'none';
  if (Array.isArray(v)) {
    if (!v.length) return '—';
    return h('span', { class: 'chans' }, v.map((x, i) => h('span', { class: 'chan' }, h('span', { class: 'muted' }, typeof perChannel === 'function' ? perChannel(i) : `[${i}]`), ' ', fmt(x, 5))));
  }
  if (key === 'settling_time' && v == null) return 'never settled';
  const s = fmt(v, 6);
  return unit && v != null ? `${s} ${unit}` : s;
}

/** One row per metric; every key of the summary appears (unknown ones at the end). */
export function renderSummary(summary, spec) {
  const rows = [];
  const known = new Set();
  for (const [key, label, help, per] of METRICS) {
    known.add(key);
    if (!(key in summary)) continue;
    const unit = typeof per === 'string' ? per : null;
    rows.push(h('tr', { dataset: { metric: key, value: JSON.stringify(summary[key]) } },
      h('th', { title: help }, label, h('div', { class: 'help' }, help)),
      h('td', null, cellValue(key, summary[key], per, unit))));
  }
  for (const [key, v] of Object.entries(summary)) {
    if (known.has(key)) continue;
    rows.push(h('tr', { dataset: { metric: key, value: JSON.stringify(v) } }, h('th', null, key),
      h('td', null, typeof v === 'object' && v != null && !Array.isArray(v) ? h('code', null, JSON.stringify(v)) : cellValue(key, v))));
  }
  const kb = spec && spec.controller && spec.controller.kb;
  const kc = spec && spec.constraints && spec.constraints.kc;
  const note = kb || kc ? h('p', { class: 'muted small' }, `Bounds: kb = (${(kb || []).map((x) => fmt(x)).join(', ')}), kc = (${(kc || []).map((x) => fmt(x)).join(', ')}).`) : null;
  return h('div', null, h('table', { class: 'metrics', id: 'summary-table' }, h('tbody', null, rows)), note);
}

/** Flatten numbers of a summary for side-by-side: [{key, label, lower}] and value getters. */
function flatRows(runs) {
  const rows = [];
  for (const [key, label, help, per, lower] of METRICS) {
    if (key === 'warnings') continue;
    const vals = runs.map((r) => (r.summary ? r.summary[key] : undefined));
    if (vals.every((v) => v === undefined)) continue;
    if (vals.some(Array.isArray)) {
      const len = Math.max(...vals.map((v) => (Array.isArray(v) ? v.length : 0)));
      for (let i = 0; i < len; i++) {
        rows.push({ key: `${key}[${i}]`, label: `${label} · ${typeof per === 'function' ? per(i) : i}`, help, lower, vals: vals.map((v) => (Array.isArray(v) ? v[i] : undefined)) });
      }
    } else if (key === 'state_violation') {
      rows.push({ key, label, help, vals: vals.map((v) => (v ? violationText(v) : 'none')), text: true });
    } else if (key === 'ended_at') {
      rows.push({ key, label, help, vals: vals.map((v) => (v ? endedText(v) : 'no')), text: true });
    } else rows.push({ key, label, help, lower, vals, unit: typeof per === 'string' ? per : '' });
  }
  return rows;
}

/** What differs between the runs' specs, as dotted paths. */
function specDiff(runs) {
  const flat = (o, p = '', out = {}) => {
    if (o && typeof o === 'object') {
      if (Array.isArray(o)) o.forEach((v, i) => flat(v, `${p}[${i}]`, out));
      else for (const [k, v] of Object.entries(o)) flat(v, p ? `${p}.${k}` : k, out);
    } else out[p] = o;
    return out;
  };
  const flats = runs.map((r) => flat(r.spec || {}));
  const keys = new Set(flats.flatMap((f) => Object.keys(f)));
  return [...keys].filter((k) => new Set(flats.map((f) => JSON.stringify(f[k]))).size > 1).sort();
}

export function renderCompareTable(runs) {
  const head = h('tr', null, h('th', null, 'Metric'), runs.map((r) => h('th', { class: 'run-col' },
    h('span', { class: 'swatch', style: `background:${r.color}` }), h('a', { href: `#/jobs/${r.id}` }, r.label),
    h('div', { class: 'muted small' }, r.status.replace('_', ' ')))),
  runs.length === 2 ? h('th', { title: 'second minus first' }, 'Δ (2nd − 1st)') : null);
  const body = [];
  const diffs = specDiff(runs);
  for (const p of diffs.slice(0, 12)) {
    body.push(h('tr', { class: 'spec-diff' }, h('th', null, h('code', null, p)), runs.map((r) => {
      const v = p.split(/\.|\[|\]/).filter(Boolean).reduce((o, k) => (o == null ? o : o[k]), r.spec);
      return h('td', null, typeof v === 'number' ? fmt(v, 6) : JSON.stringify(v));
    }), runs.length === 2 ? h('td') : null));
  }
  for (const row of flatRows(runs)) {
    const nums = row.vals.filter((v) => typeof v === 'number');
    const best = row.lower != null && nums.length > 1 ? (row.lower ? Math.min(...nums) : Math.max(...nums)) : null;
    const cells = row.vals.map((v) => h('td', { class: best != null && v === best ? 'best' : null, dataset: { value: JSON.stringify(v ?? null) } },
      row.text ? v : v == null ? (row.key === 'settling_time' ? 'never' : '—') : `${fmt(v, 6)}${row.unit ? ` ${row.unit}` : ''}`));
    let delta = null;
    if (runs.length === 2) {
      const [a, b] = row.vals;
      delta = h('td', { class: 'delta' }, typeof a === 'number' && typeof b === 'number'
        ? `${b - a >= 0 ? '+' : ''}${fmt(b - a, 4)}${a !== 0 ? ` (${(((b - a) / Math.abs(a)) * 100).toFixed(1)}%)` : ''}` : '');
    }
    body.push(h('tr', { dataset: { metric: row.key } }, h('th', { title: row.help }, row.label), cells, delta));
  }
  return h('div', { class: 'table-wrap' },
    diffs.length ? h('p', { class: 'muted small' }, `Rows in italics are the spec fields that differ${diffs.length > 12 ? ` (first 12 of ${diffs.length})` : ''}; bold marks the better value.`) : h('p', { class: 'muted small' }, 'The specs are identical; bold marks the better value.'),
    h('table', { class: 'metrics compare', id: 'compare-table' }, h('thead', null, head), h('tbody', null, body)));
}

export function renderHistory(jobs, selected, onToggle, currentId) {
  if (!jobs.length) return h('p', { class: 'muted' }, 'No runs yet.');
  const rows = jobs.map((j) => {
    // An ensemble row: its member and variant counts, the base variant's means (x̄).
    const st = j.statistics;
    const vs = Object.keys((st && st.variants) || {});
    const b = st && st.variants && st.variants.base;
    const s = b ? Object.fromEntries(['output_index', 'control_effort_index', 'settling_time'].map((k) => [k, b[k] && b[k].mean])) : j.summary || {};
    const pb = b && b.p_barrier_crossed;
    const cb = h('input', { type: 'checkbox', checked: selected.has(j.id), disabled: !FINISHED.has(j.status) || !!st, title: 'Select for overlay', 'aria-label': `select ${j.id}` });
    cb.addEventListener('change', () => onToggle(j.id, cb.checked));
    const t = j.progress && j.progress.t_end ? ` ${Math.round((100 * j.progress.t) / j.progress.t_end)}%` : '';
    return h('tr', { dataset: { job: j.id }, class: j.id === currentId ? 'current' : null },
      h('td', null, cb),
      h('td', null, h('a', { href: `#/jobs/${j.id}` }, `#${shortId(j.id)}`)),
      h('td', { class: 'muted' }, timeAgo(j.created_at)),
      h('td', null, h('span', { class: `badge st-${j.status}` }, j.status.replace('_', ' ')), !FINISHED.has(j.status) ? t : ''),
      h('td', null, j.preset || h('span', { class: 'muted' }, 'custom'), st ? h('span', { class: 'badge ens', title: vs.join(', ') }, `ensemble ×${st.runs}${vs.length > 1 ? ` · ${vs.length} variants` : ''}`) : null),
      h('td', { class: 'num' }, b ? 'x̄ ' : '', fmt(s.output_index)),
      h('td', { class: 'num' }, b ? 'x̄ ' : '', fmt(s.control_effort_index)),
      h('td', { class: 'num' }, s.settling_time != null ? `${fmt(s.settling_time)} s` : j.summary || b ? 'never' : '—'),
      h('td', null, pb ? `P(barrier crossed) ${pb.k}/${pb.n}` : s.ended_at ? `${REASON[s.ended_at.reason] || s.ended_at.reason} @ ${fmt(s.ended_at.time)} s` : s.state_violation ? `x${sub(s.state_violation.channel)} > kc @ ${fmt(s.state_violation.time)} s` : ''),
      h('td', null, FINISHED.has(j.status) && !st ? h('a', { href: `/api/jobs/${j.id}/trajectory?format=csv`, download: `backstep-${shortId(j.id)}.csv` }, 'CSV') : ''));
  });
  return h('div', { class: 'table-wrap' }, h('table', { class: 'history', id: 'history-table' },
    h('thead', null, h('tr', null, ['', 'run', 'created', 'status', 'preset', 'output idx', 'effort idx', 'settling', 'notes', ''].map((x) => h('th', null, x)))),
    h('tbody', null, rows)));
}
