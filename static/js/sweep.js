// Sweeps (SPEC 6.5): the points table, the mean output index against one axis with its 95 %
// band (a heat map of it for two axes), and each variant's Pareto front of mean output index
// against mean control effort, whose points open that point's runs when clicked.
import { h, fmt } from './util.js';
import { color } from './plots.js';

const SVG = 'http://www.w3.org/2000/svg';
const W = 420;
const H = 260;
const PAD = { l: 56, r: 12, t: 12, b: 36 };

function svg(tag, attrs = {}, ...children) {
  const el = document.createElementNS(SVG, tag);
  for (const [k, v] of Object.entries(attrs)) if (v != null) el.setAttribute(k, v);
  for (const c of children.flat()) if (c != null) el.append(c);
  return el;
}

/** The mean and interval of a metric of a variant at a point. */
export const metricAt = (point, variant, key) => point.statistics.variants[variant]?.[key] || {};

/** A scalar axis value, or the first element of an array value (its scale moves them all). */
const axisNumber = (v) => (Array.isArray(v) ? v[0] : v);

/** A linear map of [lo, hi] onto [a, b], padded when lo = hi. */
function scale(values, a, b) {
  const finite = values.filter(Number.isFinite);
  let lo = Math.min(...finite);
  let hi = Math.max(...finite);
  if (!finite.length) { lo = 0; hi = 1; }
  if (lo === hi) { lo -= 1; hi += 1; }
  const f = (v) => a + ((v - lo) / (hi - lo)) * (b - a);
  f.lo = lo; f.hi = hi;
  return f;
}

function axes(x, y, xLabel, yLabel) {
  const g = svg('g', { class: 'axes' });
  g.append(svg('line', { x1: PAD.l, y1: H - PAD.b, x2: W - PAD.r, y2: H - PAD.b, stroke: '#888' }),
    svg('line', { x1: PAD.l, y1: PAD.t, x2: PAD.l, y2: H - PAD.b, stroke: '#888' }));
  for (const v of [x.lo, (x.lo + x.hi) / 2, x.hi]) g.append(svg('text', { x: x(v), y: H - PAD.b + 14, 'text-anchor': 'middle', 'font-size': 10 }, fmt(v, 3)));
  for (const v of [y.lo, (y.lo + y.hi) / 2, y.hi]) g.append(svg('text', { x: PAD.l - 4, y: y(v) + 3, 'text-anchor': 'end', 'font-size': 10 }, fmt(v, 3)));
  g.append(svg('text', { x: (PAD.l + W - PAD.r) / 2, y: H - 4, 'text-anchor': 'middle', 'font-size': 11 }, xLabel),
    svg('text', { x: 12, y: (PAD.t + H - PAD.b) / 2, 'text-anchor': 'middle', 'font-size': 11, transform: `rotate(-90 12 ${(PAD.t + H - PAD.b) / 2})` }, yLabel));
  return g;
}

/** Mean output index against the one axis, a line per variant with its 95 % band. */
function linePlot(sweep, variants) {
  const axis = sweep.axes[0];
  const xs = sweep.points.map((p) => axisNumber(p.values[axis]));
  const ys = sweep.points.flatMap((p) => variants.flatMap((v) => { const m = metricAt(p, v, 'output_index'); return [m.mean, ...(m.ci95 || [])]; }));
  const x = scale(xs, PAD.l, W - PAD.r);
  const y = scale(ys, H - PAD.b, PAD.t);
  const root = svg('svg', { id: 'sweep-line', width: W, height: H, viewBox: `0 0 ${W} ${H}` }, axes(x, y, axis, 'mean output index'));
  variants.forEach((v, k) => {
    const rows = sweep.points.map((p) => [axisNumber(p.values[axis]), metricAt(p, v, 'output_index')]).sort((a, b) => a[0] - b[0]);
    const band = rows.filter(([, m]) => m.ci95);
    if (band.length > 1) {
      const upper = band.map(([xv, m]) => `${x(xv)},${y(m.ci95[1])}`);
      const lower = band.reverse().map(([xv, m]) => `${x(xv)},${y(m.ci95[0])}`);
      root.append(svg('polygon', { points: [...upper, ...lower].join(' '), fill: color(k), 'fill-opacity': 0.15, stroke: 'none', class: 'band', 'data-variant': v }));
    }
    root.append(svg('polyline', { points: rows.filter(([, m]) => m.mean != null).map(([xv, m]) => `${x(xv)},${y(m.mean)}`).join(' '), fill: 'none', stroke: color(k), 'stroke-width': 2, class: 'mean', 'data-variant': v }));
  });
  return root;
}

/** Mean output index of the base over two axes, one cell per point, darker for larger. */
function heatMap(sweep) {
  const [ax, ay] = sweep.axes;
  const xs = [...new Set(sweep.points.map((p) => axisNumber(p.values[ax])))].sort((a, b) => a - b);
  const ys = [...new Set(sweep.points.map((p) => axisNumber(p.values[ay])))].sort((a, b) => a - b);
  const values = sweep.points.map((p) => metricAt(p, 'base', 'output_index').mean).filter(Number.isFinite);
  const lo = Math.min(...values);
  const hi = Math.max(...values);
  const cw = (W - PAD.l - PAD.r) / Math.max(xs.length, 1);
  const ch = (H - PAD.t - PAD.b) / Math.max(ys.length, 1);
  const root = svg('svg', { id: 'sweep-heat', width: W, height: H, viewBox: `0 0 ${W} ${H}` });
  for (const p of sweep.points) {
    const m = metricAt(p, 'base', 'output_index').mean;
    const i = xs.indexOf(axisNumber(p.values[ax]));
    const j = ys.indexOf(axisNumber(p.values[ay]));
    const t = Number.isFinite(m) && hi > lo ? (m - lo) / (hi - lo) : 0.5;
    const light = Math.round(92 - 60 * t);
    root.append(svg('rect', { x: PAD.l + i * cw, y: H - PAD.b - (j + 1) * ch, width: cw, height: ch, fill: `hsl(215 70% ${light}%)`, class: 'cell', 'data-index': p.index, 'data-value': m },
      svg('title', {}, `${ax} = ${fmt(axisNumber(p.values[ax]))}, ${ay} = ${fmt(axisNumber(p.values[ay]))}: output index ${fmt(m)}`)));
  }
  root.append(svg('text', { x: (PAD.l + W - PAD.r) / 2, y: H - 4, 'text-anchor': 'middle', 'font-size': 11 }, `${ax} (${fmt(xs[0], 3)} … ${fmt(xs[xs.length - 1], 3)})`),
    svg('text', { x: 12, y: (PAD.t + H - PAD.b) / 2, 'text-anchor': 'middle', 'font-size': 11, transform: `rotate(-90 12 ${(PAD.t + H - PAD.b) / 2})` }, `${ay} (${fmt(ys[0], 3)} … ${fmt(ys[ys.length - 1], 3)})`));
  return root;
}

/** Every point of every variant by mean effort and mean output index; the fronts joined. */
function paretoPlot(sweep, variants, onPoint) {
  const pts = sweep.points.flatMap((p) => variants.map((v) => [p, v, metricAt(p, v, 'control_effort_index').mean, metricAt(p, v, 'output_index').mean]))
    .filter(([, , e, o]) => Number.isFinite(e) && Number.isFinite(o));
  const x = scale(pts.map((q) => q[2]), PAD.l, W - PAD.r);
  const y = scale(pts.map((q) => q[3]), H - PAD.b, PAD.t);
  const root = svg('svg', { id: 'sweep-pareto', width: W, height: H, viewBox: `0 0 ${W} ${H}` }, axes(x, y, 'mean control effort index', 'mean output index'));
  variants.forEach((v, k) => {
    const front = (sweep.fronts?.[v] || []).map((f) => `${x(f.control_effort_index.mean)},${y(f.output_index.mean)}`);
    if (front.length > 1) root.append(svg('polyline', { points: front.join(' '), fill: 'none', stroke: color(k), 'stroke-dasharray': '4 3', class: 'front', 'data-variant': v }));
  });
  for (const [p, v, e, o] of pts) {
    const k = variants.indexOf(v);
    const on = (sweep.pareto?.[v] || []).includes(p.index);
    const dot = svg('circle', { cx: x(e), cy: y(o), r: on ? 5 : 3.5, fill: on ? color(k) : '#fff', stroke: color(k), 'stroke-width': 1.5, class: `point${on ? ' on-front' : ''}`, 'data-index': p.index, 'data-variant': v, style: 'cursor: pointer' },
      svg('title', {}, `point ${p.index} (${v}): ${Object.entries(p.values).map(([a, b]) => `${a} = ${JSON.stringify(b)}`).join(', ')}; effort ${fmt(e)}, output ${fmt(o)}${on ? ' — on the front' : ''}`));
    dot.addEventListener('click', () => onPoint?.(p, v));
    root.append(dot);
  }
  return root;
}

const cell = (m) => (m?.mean == null ? '—' : `${fmt(m.mean)}${m.ci95 ? ` [${fmt(m.ci95[0])}, ${fmt(m.ci95[1])}]` : ''}`);

/** The sweep's view: plots and the points table. `onPoint(point, variant)` opens its runs. */
export function renderSweep(sweep, onPoint) {
  const variants = Object.keys(sweep.points[0]?.statistics.variants || { base: 1 });
  const rows = sweep.points.flatMap((p) => variants.map((v) => h('tr', { dataset: { index: p.index, variant: v } },
    h('td', { class: 'num' }, p.index), ...sweep.axes.map((a) => h('td', { class: 'num' }, [p.values[a]].flat().map((x) => fmt(x, 6)).join(', '))), h('td', null, v),
    h('td', { class: 'num', dataset: { k: 'output_index' } }, cell(metricAt(p, v, 'output_index'))),
    h('td', { class: 'num', dataset: { k: 'control_effort_index' } }, cell(metricAt(p, v, 'control_effort_index'))),
    h('td', { class: 'num' }, fmt(metricAt(p, v, 'p_barrier_crossed').p)),
    h('td', null, (sweep.pareto?.[v] || []).includes(p.index) ? 'yes' : ''))));
  const table = h('table', { class: 'metrics stats', id: 'sweep-points' },
    h('thead', null, h('tr', null, ['point', ...sweep.axes, 'variant', 'output index', 'control effort', 'P(barrier)', 'front'].map((x) => h('th', null, x)))),
    h('tbody', null, rows));
  const numeric = sweep.points.length > 0;
  const shape = sweep.axes.length === 1 && numeric ? linePlot(sweep, variants) : sweep.axes.length === 2 && numeric ? heatMap(sweep) : null;
  return h('div', { class: 'sweep' },
    h('p', { class: 'muted' }, `${sweep.points.length} of ${sweep.requested_points} points finished. Click a point of the Pareto plot to open its runs.`),
    h('div', { class: 'sweep-plots' }, shape, numeric ? paretoPlot(sweep, variants, onPoint) : null),
    table);
}

/** The best objective so far against the evaluations (feasible ones only). */
export function bestSoFar(evaluations) {
  let best = null;
  return evaluations.map((e) => {
    if (e.feasible && e.objective != null && (best == null || e.objective < best)) best = e.objective;
    return best;
  });
}

/** A tuning run's view: best so far against evaluations, the best and its validation. */
export function renderTune(tune) {
  const best = bestSoFar(tune.evaluations);
  const all = tune.evaluations.map((e) => e.objective).filter(Number.isFinite);
  const x = scale(tune.evaluations.map((_, i) => i), PAD.l, W - PAD.r);
  const y = scale([...all, ...best.filter(Number.isFinite)], H - PAD.b, PAD.t);
  const plot = svg('svg', { id: 'tune-progress', width: W, height: H, viewBox: `0 0 ${W} ${H}` }, axes(x, y, 'evaluation', `${tune.minimize} (best feasible so far)`));
  tune.evaluations.forEach((e, i) => {
    if (e.objective != null) plot.append(svg('circle', { cx: x(i), cy: y(e.objective), r: 3, fill: e.feasible ? '#2b8a3e' : '#c92a2a', class: 'evaluation' }));
  });
  const line = best.map((b, i) => (b == null ? null : `${x(i)},${y(b)}`)).filter(Boolean);
  if (line.length) plot.append(svg('polyline', { points: line.join(' '), fill: 'none', stroke: '#1f6fd1', 'stroke-width': 2, class: 'best' }));
  const v = tune.validation;
  return h('div', { class: 'tune' },
    h('p', null, `${tune.evaluations.length} of ${tune.budget} evaluations.`,
      tune.best ? ` Best: evaluation ${tune.best.evaluation}, ${tune.minimize} = ${fmt(tune.best.objective)}${tune.best.feasible ? '' : ' (infeasible)'}, ${Object.entries(tune.best.values).map(([a, b]) => `${a} = ${fmt(b)}`).join(', ')}.` : '',
      v ? ` On fresh paths (seed ${v.seed}): ${fmt(v.objective)}; the constraints ${v.constraints_hold ? 'still hold' : 'do not hold'}.` : ''),
    plot);
}

/** A sweep as CSV, one row per point and variant (the columns of `backstep simulate --format csv`, fewer metrics). */
export function sweepCsv(sweep) {
  const variants = Object.keys(sweep.points[0]?.statistics.variants || { base: 1 });
  const keys = ['output_index', 'control_effort_index', 'settling_time'];
  const head = ['point', ...sweep.axes, 'variant', 'runs', ...keys.flatMap((k) => [k, `${k}_lo`, `${k}_hi`]), 'p_barrier_crossed', 'pareto'];
  const rows = sweep.points.flatMap((p) => variants.map((v) => [p.index, ...sweep.axes.map((a) => (Array.isArray(p.values[a]) ? p.values[a].join(';') : p.values[a])), v,
    p.statistics.runs ?? '', ...keys.flatMap((k) => { const m = metricAt(p, v, k); return [m.mean ?? '', m.ci95?.[0] ?? '', m.ci95?.[1] ?? '']; }),
    metricAt(p, v, 'p_barrier_crossed').p ?? '', (sweep.pareto?.[v] || []).includes(p.index)]));
  return [head, ...rows].map((r) => r.join(',')).join('\n') + '\n';
}

/** A tuning run's evaluations as CSV: one row per evaluation with its values, objective and feasibility. */
export function tuneCsv(tune) {
  const names = Object.keys(tune.evaluations[0]?.values || {});
  const rows = tune.evaluations.map((e, i) => [i, ...names.map((n) => e.values[n]), e.objective ?? '', e.feasible, e.violation ?? '', JSON.stringify(e.error || '')]);
  return [['evaluation', ...names, tune.minimize, 'feasible', 'violation', 'error'], ...rows].map((r) => r.join(',')).join('\n') + '\n';
}
