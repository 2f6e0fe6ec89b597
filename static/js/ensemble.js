// Ensembles and paired comparisons (SPEC 5.5): band plots, statistics and paired differences.
import { element, fmt, sub, getPath, words } from './util.js';
import { color, faultMark, boundPair } from './plots.js';
import { metrics } from './tables.js';
import { constants } from './api.js';

/** A pseudo run for PlotBoard: a column per variant, signal and quantile, and its own cards. */
export function bandRun(run) {
  const { bands } = run.stats;
  const vs = run.job.ensemble.variants;
  const cols = { t: bands[vs[0]].t };
  for (const v of vs) for (const [sig, b] of Object.entries(bands[v])) if (b?.mean) for (const q in b) cols[`${v}|${sig}|${q}`] = b[q];
  const n = Object.keys(bands[vs[0]]).filter((s) => /^x\d+$/.test(s)).length;
  return { ...run, cols, samples: cols.t.length, cards: () => bandCards(vs, run.spec || {}, n) };
}

function bandCards(vs, spec, n) {
  // Per variant, in its own colour: the 95% and 5% edges with the band between them, the
  // mean, the median dashed; one legend entry a variant (its mean), the others hidden.
  const chart = (ylabel, sig, lim, name, fit = false) => ({
    ylabel, fit,
    series: vs.flatMap((v, k) => [['q95', '95%', 0.8], ['q05', '5%', 0.8], ['mean', 'mean', 2.2], ['q50', 'median', 1.3, [5, 4]]]
      .map(([q, l, width, dash]) => ({ col: `${v}|${sig}|${q}`, label: q === 'mean' ? `${v}: mean, median dashed, 5–95% band` : `${v} ${l}`, legend: q === 'mean', stroke: color(k) + (width < 1 ? '55' : k ? 'c0' : ''), width, dash }))),
    bands: vs.map((v, k) => ({ series: [4 * k + 1, 4 * k + 2], fill: `${color(k)}24` })),
    bounds: () => (typeof lim === 'number' ? boundPair(lim, name) : []),
    vmarks: () => (typeof f === 'number' ? [faultMark(f)] : []),
  });
  const f = getPath(spec, 'actuator.fault.onset');
  const kb = getPath(spec, 'controller.kb') || [];
  const kc = getPath(spec, 'constraints.kc') || [];
  const fig = `mean, median (dashed), 5–95% band · ${vs.join(' vs ')}`;
  return [
    // y − y_d is far inside ±kb₁: its own scale ("Fit y" off shows the barrier).
    { id: 'e', title: 'Tracking error y − y_d (own scale; Fit y off: ±kb₁)', fig, charts: [chart('y − y_d', 'e', kb[0], 'kb₁', true)] },
    { id: 'x', title: 'States x_i and constraints ±kc_i', fig, charts: Array.from({ length: n }, (_, i) => chart(`x${sub(i + 1)}`, `x${i + 1}`, kc[i], `kc${sub(i + 1)}`)) },
    { id: 'u', title: 'Plant input u', fig, charts: [chart('u', 'u')] },
  ];
}

// ---- tables ------------------------------------------------------------------------------

const probs = () => constants.ensemble_metrics.map((m) => m.name).filter((k) => k.startsWith('p_'));

/** [key, label, help, getter] for every metric in `obj`, in METRICS order, channels split. */
function metricRows(obj) {
  const keys = Object.keys(obj).filter((k) => !k.startsWith('p_') && obj[k] && typeof obj[k] === 'object' && 'mean' in ([obj[k]].flat()[0] || {}));
  const METRICS = metrics();
  const rank = (k) => { const i = METRICS.findIndex((m) => m[0] === k); return i < 0 ? 99 : i; };
  return keys.sort((a, b) => rank(a) - rank(b)).flatMap((key) => {
    const m = METRICS[rank(key)] || [key, key, ''];
    const v = obj[key];
    return Array.isArray(v) ? v.map((_, i) => [`${key}[${i}]`, `${m[1]} · ${typeof m[3] === 'function' ? m[3](i) : i + 1}`, m[2], (o) => o[key] && o[key][i]])
      : [[key, m[1], m[2], (o) => o[key]]];
  });
}

const ci = (c) => (Array.isArray(c) ? `[${fmt(c[0], 5)}, ${fmt(c[1], 5)}]` : '—');
const json = (v) => JSON.stringify(v ?? null);
const num = (text, data) => element('td', { class: 'num', dataset: data }, text);
const table = (id, note, head, body) => element('div', { class: 'table-wrap', tabindex: 0, role: 'region', 'aria-label': note }, element('p', { class: 'muted small' }, note),
  element('table', { class: 'metrics stats', id }, element('thead', null, element('tr', null, head.map((x) => element('th', null, x)))), element('tbody', null, body)));

/** Per variant and metric: mean ± sd, 95% CI, min, max, n; the probabilities with Wilson intervals. */
export function renderStatistics(st, vs) {
  const base = st.variants[vs[0]] || {};
  const body = [];
  const group = (key, label, help, cells) => vs.forEach((v, k) => body.push(element('tr', { class: k ? null : 'first', dataset: { variant: v, metric: key } },
    k ? null : element('th', { rowspan: vs.length, title: help }, label, element('div', { class: 'help' }, help)),
    element('td', { class: 'var' }, element('span', { class: 'swatch', style: `background:${color(k)}` }), v), cells(st.variants[v] || {}))));
  const done = st.runs;
  for (const [key, label, help, get] of metricRows(base)) {
    group(key, label, help, (o) => {
      const s = get(o) || {};
      // A metric only some members have (the settling time of those that settled) says so.
      const some = s.n != null && s.n < done;
      return [num(s.mean == null ? '—' : `${fmt(s.mean, 5)} ± ${fmt(s.sd, 3)}`, { mean: json(s.mean) }), num(ci(s.ci95), { ci: json(s.ci95) }), num(fmt(s.min, 5)), num(fmt(s.max, 5)),
        element('td', { class: `num${some ? ' flag' : ''}`, dataset: { n: s.n }, title: some ? `only the ${s.n} of ${done} members that have it${key === 'settling_time' ? ` (the others did not settle: see P(settled))` : ''}` : null }, some ? `${s.n} of ${done}` : s.n)];
    });
  }
  for (const key of probs()) {
    if (key in base) group(key, `P(${words(key.slice(2))})`, constants.ensemble_metrics.find((m) => m.name === key).description, (o) => { const p = o[key] || {}; return [num(p.p == null ? '—' : `${fmt(p.p, 4)} (${p.k}/${p.n})`, { mean: json(p.p) }), num(ci(p.ci95), { ci: json(p.ci95) }), element('td'), element('td'), num(p.n)]; });
  }
  return table('stats-table', `Over ${done}${st.requested_runs > done ? ` of ${st.requested_runs}` : ''} member(s) per variant, all variants on the same noise paths. 95% CI: Student's t for means, Wilson for probabilities.`,
    ['Metric', 'Variant', 'mean ± sd', '95% CI', 'min', 'max', 'n'], body);
}

/** Paired differences a − b with their 95% CI; bold where the CI excludes 0. */
export function renderDifferences(st) {
  const ds = st.differences || [];
  if (!ds.length) return element('p', { class: 'muted' }, 'One variant only: add a variant to see paired differences.');
  const body = ds.flatMap((d) => metricRows(d).map(([key, label, help, get], i, rows) => {
    const s = get(d) || {};
    const c = s.ci95;
    const sig = Array.isArray(c) && (c[0] > 0 || c[1] < 0);
    return element('tr', { class: `${sig ? 'sig' : ''}${i ? '' : ' first'}`, dataset: { a: d.a, b: d.b, metric: key, mean: json(s.mean), ci: json(c), excludes0: sig } },
      i ? null : element('th', { rowspan: rows.length }, `${d.a} − ${d.b}`),
      element('td', { title: help }, label), num(fmt(s.mean, 5)), num(ci(c)),
      element('td', null, !c ? '—' : sig ? `✔ excludes 0: ${d.a} ${c[1] < 0 ? 'lower' : 'higher'}` : 'includes 0'));
  }));
  return table('diff-table', 'Member by member on the same noise path, a minus b. Bold: the 95% interval excludes 0.', ['a − b', 'Metric', 'mean', '95% CI', 'CI vs 0'], body);
}
