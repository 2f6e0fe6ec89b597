// Sweeps (SPEC 6.5): the points table, the mean output index against one axis with its 95 %
// band (a heat map of it for two axes), and each variant's Pareto front of mean output index
// against mean control effort, whose points open that point's runs when clicked.
import { h, fmt, words } from './util.js';
import { color } from './plots.js';
import { metrics } from './tables.js';
import { studyChart, studyWidth } from './studyplot.js';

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

/** A metric's axis label: its display name and the service's unit. */
function metricLabel(key) {
  const m = metrics().find((x) => x[0] === key);
  return m ? `${m[1]}${typeof m[3] === 'string' && m[3] ? ` (${m[3]})` : ''}` : key.replace(/_/g, ' ');
}

/** Mean output index against the one axis, a line per variant with its 95 % band (uPlot). */
function linePlot(sweep, variants, log) {
  const axis = sweep.axes[0];
  const rows = sweep.points.map((p) => [axisNumber(p.values[axis]), p]).filter(([v]) => Number.isFinite(v)).sort((a, b) => a[0] - b[0]);
  const x = rows.map(([v]) => v);
  const series = [];
  const bands = [];
  variants.forEach((v, k) => {
    const m = rows.map(([, p]) => metricAt(p, v, 'output_index'));
    series.push({ label: `mean (${v})`, ys: m.map((q) => q.mean ?? null), stroke: color(k), points: 'filled' });
    if (m.some((q) => q.ci95)) {
      series.push({ label: `95 % upper (${v})`, ys: m.map((q) => q.ci95?.[1] ?? null), stroke: `${color(k)}66`, width: 1, dash: [4, 3] },
        { label: `95 % lower (${v})`, ys: m.map((q) => q.ci95?.[0] ?? null), stroke: `${color(k)}66`, width: 1, dash: [4, 3] });
      bands.push([series.length - 1, series.length, `${color(k)}26`]);
    }
  });
  return studyChart({ id: 'sweep-line', title: `${metricLabel('output_index')} against ${axis}`, note: 'means with their 95 % intervals',
    xlabel: axis, ylabel: `${metricLabel('output_index')}, mean`, xlog: log, x, series, bands, width: studyWidth() });
}

/** A cell's colour: light for the smallest mean output index (t = 0), dark for the largest. */
const shade = (t) => `hsl(215 70% ${Math.round(92 - 60 * t)}%)`;

/** Mean output index of the base over two axes, one cell per point, darker for larger; a colour bar. */
function heatMap(sweep) {
  const [ax, ay] = sweep.axes;
  const xs = [...new Set(sweep.points.map((p) => axisNumber(p.values[ax])))].sort((a, b) => a - b);
  const ys = [...new Set(sweep.points.map((p) => axisNumber(p.values[ay])))].sort((a, b) => a - b);
  const values = sweep.points.map((p) => metricAt(p, 'base', 'output_index').mean).filter(Number.isFinite);
  const lo = Math.min(...values);
  const hi = Math.max(...values);
  const R = 84; // the colour bar's room on the right
  const cw = (W - PAD.l - R) / Math.max(xs.length, 1);
  const ch = (H - PAD.t - PAD.b) / Math.max(ys.length, 1);
  const root = svg('svg', { id: 'sweep-heat', class: 'study-svg', viewBox: `0 0 ${W} ${H}`, role: 'img', 'aria-label': `mean output index over ${ax} and ${ay}` });
  for (const p of sweep.points) {
    const m = metricAt(p, 'base', 'output_index').mean;
    const i = xs.indexOf(axisNumber(p.values[ax]));
    const j = ys.indexOf(axisNumber(p.values[ay]));
    const t = Number.isFinite(m) && hi > lo ? (m - lo) / (hi - lo) : 0.5;
    root.append(svg('rect', { x: PAD.l + i * cw, y: H - PAD.b - (j + 1) * ch, width: cw, height: ch, fill: shade(t), class: 'cell', 'data-index': p.index, 'data-value': m },
      svg('title', {}, `${ax} = ${fmt(axisNumber(p.values[ax]))}, ${ay} = ${fmt(axisNumber(p.values[ay]))}: output index ${fmt(m)}`)));
  }
  // The colour bar: largest at the top, its values in words at the top, middle and bottom.
  const [y0, y1, bx] = [PAD.t, H - PAD.b, W - R + 10];
  const grad = svg('linearGradient', { id: 'sweep-heat-scale', x1: 0, y1: 1, x2: 0, y2: 0 },
    [0, 0.25, 0.5, 0.75, 1].map((t) => svg('stop', { offset: t, 'stop-color': shade(hi > lo ? t : 0.5) })));
  const ticks = hi > lo ? [[lo, y1], [(lo + hi) / 2, (y0 + y1) / 2], [hi, y0]] : values.length ? [[lo, (y0 + y1) / 2]] : [];
  root.append(svg('defs', {}, grad),
    svg('g', { class: 'colour-bar', 'data-lo': lo, 'data-hi': hi },
      svg('rect', { x: bx, y: y0, width: 12, height: y1 - y0, fill: 'url(#sweep-heat-scale)', stroke: '#495057' }, svg('title', {}, `colour scale: mean output index, ${fmt(lo)} (light) to ${fmt(hi)} (dark)`)),
      ticks.map(([v, ty]) => svg('text', { x: bx + 16, y: ty, 'dominant-baseline': 'middle', 'font-size': 11, fill: '#212529', class: 'tick' }, fmt(v, 3))),
      svg('text', { x: W - 6, y: (y0 + y1) / 2, 'text-anchor': 'middle', 'font-size': 11, fill: '#212529', transform: `rotate(-90 ${W - 6} ${(y0 + y1) / 2})` }, 'mean output index')));
  root.append(svg('text', { x: (PAD.l + W - R) / 2, y: H - 4, 'text-anchor': 'middle', 'font-size': 11 }, `${ax} (${fmt(xs[0], 3)} … ${fmt(xs[xs.length - 1], 3)})`),
    svg('text', { x: 12, y: (PAD.t + H - PAD.b) / 2, 'text-anchor': 'middle', 'font-size': 11, transform: `rotate(-90 12 ${(PAD.t + H - PAD.b) / 2})` }, `${ay} (${fmt(ys[0], 3)} … ${fmt(ys[ys.length - 1], 3)})`));
  return root;
}

/**
 * Every point of every variant by mean effort and mean output index, the points on a front
 * filled and the fronts joined (uPlot); a click near a point opens its runs.
 */
function paretoPlot(sweep, variants, onPoint) {
  const pts = sweep.points.flatMap((p) => variants.map((v) => ({ point: p, index: p.index, variant: v, x: metricAt(p, v, 'control_effort_index').mean, y: metricAt(p, v, 'output_index').mean })))
    .filter((q) => Number.isFinite(q.x) && Number.isFinite(q.y));
  for (const q of pts) q.front = (sweep.pareto?.[q.variant] || []).includes(q.index);
  const x = [...new Set(pts.map((q) => q.x))].sort((a, b) => a - b);
  const column = (keep) => x.map((xv) => pts.find((q) => q.x === xv && keep(q))?.y ?? null);
  const series = variants.flatMap((v, k) => [
    { label: `${v}: on the front`, ys: column((q) => q.variant === v && q.front), stroke: color(k), points: 'filled', line: false },
    { label: `${v}: other points`, ys: column((q) => q.variant === v && !q.front), stroke: color(k), points: 'hollow', line: false },
    { label: `${v}: front`, ys: x.map((xv) => ((sweep.fronts?.[v] || []).find((f) => f.control_effort_index.mean === xv)?.output_index.mean ?? null)), stroke: color(k), width: 1.5, dash: [4, 3] },
  ]);
  const card = studyChart({ id: 'sweep-pareto', title: 'Pareto plot', note: 'filled: on the front; click a point to open its runs',
    xlabel: `${metricLabel('control_effort_index')}, mean`, ylabel: `${metricLabel('output_index')}, mean`, x, series, width: studyWidth(),
    onClick: (u, ev) => {
      const near = nearestPoint(u, pts, ev.offsetX, ev.offsetY);
      if (near) onPoint?.(near.point, near.variant);
    } });
  card.points = pts.map(({ index, variant, x: px, y: py, front }) => ({ index, variant, x: px, y: py, front }));
  return card;
}

/** The point drawn nearest to (px, py) on the plotting area, within 14 CSS pixels. */
function nearestPoint(u, pts, px, py) {
  let best = null;
  let dist = 14;
  for (const q of pts) {
    const d = Math.hypot(u.valToPos(q.x, 'x') - px, u.valToPos(q.y, 'y') - py);
    if (d <= dist) { dist = d; best = q; }
  }
  return best;
}

const cell = (m) => (m?.mean == null ? '—' : `${fmt(m.mean)}${m.ci95 ? ` [${fmt(m.ci95[0])}, ${fmt(m.ci95[1])}]` : ''}`);

/** The sweep's view: plots and the points table. `onPoint(point, variant)` opens its runs. */
export function renderSweep(sweep, onPoint, spec, status) {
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
  const log = (spec?.axes || []).find((a) => a.path === sweep.axes[0])?.scale === 'log';
  const shape = sweep.axes.length === 1 && numeric ? linePlot(sweep, variants, log) : sweep.axes.length === 2 && numeric ? heatMap(sweep) : null;
  return h('div', { class: 'sweep' },
    h('p', { class: 'muted' }, status ? h('strong', { id: 'study-end' }, `${sweepEnd(sweep, status)}. `) : `${sweep.points.length} of ${sweep.requested_points} points finished. `, 'Click a point of the Pareto plot to open its runs.'),
    h('div', { class: 'sweep-plots' }, shape, numeric ? paretoPlot(sweep, variants, onPoint) : null),
    // Scrolls sideways on a phone rather than widening the page.
    h('div', { class: 'table-wrap', tabindex: 0, role: 'region', 'aria-label': 'sweep points' }, table));
}

/** The best objective so far against the evaluations (feasible ones only). */
export function bestSoFar(evaluations) {
  let best = null;
  return evaluations.map((e) => {
    if (e.feasible && e.objective != null && (best == null || e.objective < best)) best = e.objective;
    return best;
  });
}

/**
 * Why a finished tuning run ended (SPEC 6.5): it was cancelled, it used its budget, or it
 * stopped early when its simplex had shrunk below 1e-6 (the search converged).
 */
export function tuneEnd(tune, status) {
  const n = tune.evaluations.length;
  if (status === 'cancelled') return `cancelled after ${n} of ${tune.budget} evaluations`;
  if (status !== 'completed') return `${words(status)} after ${n} of ${tune.budget} evaluations`;
  return n >= tune.budget ? `budget reached: ${n} of ${tune.budget} evaluations`
    : `stopped early after ${n} of ${tune.budget} evaluations: the search had converged (its simplex narrower than 1e-6)`;
}

/** Why a finished sweep ended: all its points, or cancelled with those finished. */
export function sweepEnd(sweep, status) {
  const n = sweep.points.length;
  return status === 'completed' ? `all ${n} points finished` : `${words(status)}: ${n} of ${sweep.requested_points} points finished`;
}

/** A tuning run's view: its evaluations and the best so far against them (uPlot), the best and its validation. */
export function renderTune(tune, status) {
  const best = bestSoFar(tune.evaluations);
  const x = tune.evaluations.map((_, i) => i);
  const objective = (feasible) => tune.evaluations.map((e) => (e.feasible === feasible && Number.isFinite(e.objective) ? e.objective : null));
  const plot = studyChart({ id: 'tune-progress', title: 'Tuning progress', note: `${tune.minimize} of each evaluation; the line: best feasible so far`,
    xlabel: 'evaluation', ylabel: metricLabel(tune.minimize), xwhole: true, x, width: studyWidth(), series: [
      { label: 'feasible', ys: objective(true), stroke: '#2b8a3e', points: 'filled', line: false },
      { label: 'infeasible', ys: objective(false), stroke: '#c92a2a', points: 'hollow', line: false },
      { label: 'best feasible so far', ys: best.map((b) => b ?? null), stroke: '#1f6fd1', width: 2 },
    ] });
  plot.best = best;
  const v = tune.validation;
  return h('div', { class: 'tune' },
    h('p', null, status ? h('strong', { id: 'study-end' }, `${tuneEnd(tune, status)}.`) : `${tune.evaluations.length} of ${tune.budget} evaluations.`,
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
