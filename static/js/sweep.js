// Sweeps (SPEC 6.5): the points table, the mean output index against one axis with its 95 %
// band (a heat map of it for two axes), and each variant's Pareto front of mean output index
// against mean control effort, whose points open that point's runs when clicked.
import { element, fmt, words } from './util.js';
import { color } from './plots.js';
import { metrics } from './tables.js';
import { studyChart, studyWidth } from './studyplot.js';

const SVG = 'http://www.w3.org/2000/svg';

/** An SVG element (the heat map's colour bar). */
function svg(tag, attrs = {}, ...children) {
  const node = document.createElementNS(SVG, tag);
  for (const [name, value] of Object.entries(attrs)) if (value != null) node.setAttribute(name, value);
  for (const child of children.flat(Infinity)) if (child != null) node.append(child);
  return node;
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

/**
 * The edges of the cells around sorted centres: halfway between neighbours, the outer ones as
 * far out as the next inner one (in log10 on a log axis, so that cells look even there).
 */
function cellEdges(centres, log) {
  const t = centres.map((v) => (log ? Math.log10(v) : v));
  const n = t.length;
  const half = n > 1 ? (t[1] - t[0]) / 2 : log ? 0.1 : Math.abs(t[0]) / 10 || 0.5;
  const halfEnd = n > 1 ? (t[n - 1] - t[n - 2]) / 2 : half;
  const edges = [t[0] - half, ...t.slice(1).map((v, i) => (v + t[i]) / 2), t[n - 1] + halfEnd];
  return log ? edges.map((e) => 10 ** e) : edges;
}

/**
 * Mean output index of the base over two axes (uPlot): one cell per point painted on the
 * chart's canvas under its grid, darker for larger, uPlot's axes (log axes as log), a colour
 * bar with its scale beside it, and the cell under the cursor named with its values.
 */
function heatMap(sweep, spec) {
  const [ax, ay] = sweep.axes;
  const logOf = (path) => (spec?.axes || []).find((a) => a.path === path)?.scale === 'log';
  const [xlog, ylog] = [logOf(ax), logOf(ay)];
  const xs = [...new Set(sweep.points.map((p) => axisNumber(p.values[ax])))].filter(Number.isFinite).sort((a, b) => a - b);
  const ys = [...new Set(sweep.points.map((p) => axisNumber(p.values[ay])))].filter(Number.isFinite).sort((a, b) => a - b);
  const means = sweep.points.map((p) => metricAt(p, 'base', 'output_index').mean).filter(Number.isFinite);
  const [lo, hi] = [Math.min(...means), Math.max(...means)];
  const [xe, ye] = [cellEdges(xs, xlog), cellEdges(ys, ylog)];
  const cells = sweep.points.map((p) => {
    const [i, j] = [xs.indexOf(axisNumber(p.values[ax])), ys.indexOf(axisNumber(p.values[ay]))];
    const value = metricAt(p, 'base', 'output_index').mean;
    const t = Number.isFinite(value) && hi > lo ? (value - lo) / (hi - lo) : 0.5;
    return { index: p.index, x: xs[i], y: ys[j], x0: xe[i], x1: xe[i + 1], y0: ye[j], y1: ye[j + 1], value, fill: Number.isFinite(value) ? shade(t) : '#f1f3f5' };
  }).filter((c) => c.x != null && c.y != null);
  const readout = element('p', { class: 'heat-readout small', 'aria-live': 'polite' }, 'Point at a cell for its values.');
  const paint = (u) => {
    const { ctx } = u;
    ctx.save();
    ctx.beginPath();
    ctx.rect(u.bbox.left, u.bbox.top, u.bbox.width, u.bbox.height);
    ctx.clip();
    for (const c of cells) {
      const [px0, px1] = [u.valToPos(c.x0, 'x', true), u.valToPos(c.x1, 'x', true)];
      const [py0, py1] = [u.valToPos(c.y0, 'y', true), u.valToPos(c.y1, 'y', true)];
      ctx.fillStyle = c.fill;
      ctx.fillRect(Math.min(px0, px1), Math.min(py0, py1), Math.abs(px1 - px0), Math.abs(py1 - py0));
    }
    ctx.restore();
  };
  const card = studyChart({ id: 'sweep-heat', title: `${metricLabel('output_index')} over ${ax} and ${ay}`, note: 'base variant, mean; darker is larger',
    xlabel: ax, ylabel: ay, xlog, ylog, x: xs, series: [{ label: 'cells', ys: xs.map(() => null), stroke: 'transparent', line: false }],
    xrange: [xe[0], xe.at(-1)], yrange: [ye[0], ye.at(-1)], width: studyWidth() - 90, legend: false, draw: paint,
    onCursor: (u) => {
      const { left, top } = u.cursor;
      const [vx, vy] = left >= 0 ? [u.posToVal(left, 'x'), u.posToVal(top, 'y')] : [NaN, NaN];
      const c = cells.find((q) => vx >= Math.min(q.x0, q.x1) && vx <= Math.max(q.x0, q.x1) && vy >= Math.min(q.y0, q.y1) && vy <= Math.max(q.y0, q.y1));
      card.dataset.cell = c ? String(c.index) : '';
      readout.textContent = c ? `point ${c.index}: ${ax} = ${fmt(c.x)}, ${ay} = ${fmt(c.y)}: mean output index ${fmt(c.value)}` : 'Point at a cell for its values.';
    } });
  card.cells = cells;
  card.classList.add('heat-card');
  const body = card.querySelector('.card-body');
  body.classList.add('heat-body');
  body.after(readout);
  body.parentNode.insertBefore(element('div', { class: 'heat-row' }, body, colourBar(lo, hi, means.length > 0)), readout);
  return card;
}

/** The colour bar: the smallest mean at the bottom, the largest at the top, five labelled ticks. */
function colourBar(lo, hi, any) {
  const [W, H, top, bottom, x] = [84, 240, 10, 230, 8];
  const stops = [0, 0.25, 0.5, 0.75, 1];
  const ticks = !any ? [] : hi > lo ? stops.map((t) => [lo + t * (hi - lo), bottom - t * (bottom - top)]) : [[lo, (top + bottom) / 2]];
  return svg('svg', { class: 'colour-bar', viewBox: `0 0 ${W} ${H}`, width: W, height: H, role: 'img', 'aria-label': `colour scale: mean output index from ${fmt(lo)} (light) to ${fmt(hi)} (dark)`, 'data-lo': lo, 'data-hi': hi },
    svg('defs', {}, svg('linearGradient', { id: 'sweep-heat-scale', x1: 0, y1: 1, x2: 0, y2: 0 }, stops.map((t) => svg('stop', { offset: t, 'stop-color': shade(hi > lo ? t : 0.5) })))),
    svg('rect', { x, y: top, width: 12, height: bottom - top, fill: 'url(#sweep-heat-scale)', stroke: '#495057' }),
    ticks.map(([v, ty]) => [svg('line', { x1: x + 12, x2: x + 16, y1: ty, y2: ty, stroke: '#495057' }),
      svg('text', { x: x + 19, y: ty, 'dominant-baseline': 'middle', 'font-size': 11, fill: '#212529', class: 'tick' }, fmt(v, 3))]),
    svg('text', { x: W - 6, y: (top + bottom) / 2, 'text-anchor': 'middle', 'font-size': 11, fill: '#212529', transform: `rotate(-90 ${W - 6} ${(top + bottom) / 2})` }, 'mean output index'));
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
  const rows = sweep.points.flatMap((p) => variants.map((v) => element('tr', { dataset: { index: p.index, variant: v } },
    element('td', { class: 'num' }, p.index), ...sweep.axes.map((a) => element('td', { class: 'num' }, [p.values[a]].flat().map((x) => fmt(x, 6)).join(', '))), element('td', null, v),
    element('td', { class: 'num', dataset: { k: 'output_index' } }, cell(metricAt(p, v, 'output_index'))),
    element('td', { class: 'num', dataset: { k: 'control_effort_index' } }, cell(metricAt(p, v, 'control_effort_index'))),
    element('td', { class: 'num' }, fmt(metricAt(p, v, 'p_barrier_crossed').p)),
    element('td', null, (sweep.pareto?.[v] || []).includes(p.index) ? 'yes' : ''))));
  const table = element('table', { class: 'metrics stats', id: 'sweep-points' },
    element('thead', null, element('tr', null, ['point', ...sweep.axes, 'variant', 'output index', 'control effort', 'P(barrier)', 'front'].map((x) => element('th', null, x)))),
    element('tbody', null, rows));
  const numeric = sweep.points.length > 0;
  const log = (spec?.axes || []).find((a) => a.path === sweep.axes[0])?.scale === 'log';
  const shape = sweep.axes.length === 1 && numeric ? linePlot(sweep, variants, log) : sweep.axes.length === 2 && numeric ? heatMap(sweep, spec) : null;
  return element('div', { class: 'sweep' },
    element('p', { class: 'muted' }, status ? element('strong', { id: 'study-end' }, `${sweepEnd(sweep, status)}. `) : `${sweep.points.length} of ${sweep.requested_points} points finished. `, 'Click a point of the Pareto plot to open its runs.'),
    element('div', { class: 'sweep-plots' }, shape, numeric ? paretoPlot(sweep, variants, onPoint) : null),
    // Scrolls sideways on a phone rather than widening the page.
    element('div', { class: 'table-wrap', tabindex: 0, role: 'region', 'aria-label': 'sweep points' }, table));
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
  const names = Object.keys(tune.evaluations[0]?.values || {});
  const table = element('table', { class: 'metrics stats', id: 'tune-evaluations' },
    element('thead', null, element('tr', null, ['evaluation', ...names, tune.minimize, 'feasible', 'best so far'].map((x) => element('th', null, x)))),
    element('tbody', null, tune.evaluations.map((e, i) => element('tr', { dataset: { evaluation: i } }, element('td', { class: 'num' }, i),
      names.map((n) => element('td', { class: 'num' }, fmt(e.values[n], 5))), element('td', { class: 'num' }, fmt(e.objective)),
      element('td', null, e.feasible ? 'yes' : 'no'), element('td', { class: 'num' }, fmt(best[i]))))));
  return element('div', { class: 'tune' },
    element('p', null, status ? element('strong', { id: 'study-end' }, `${tuneEnd(tune, status)}.`) : `${tune.evaluations.length} of ${tune.budget} evaluations.`,
      tune.best ? ` Best: evaluation ${tune.best.evaluation}, ${tune.minimize} = ${fmt(tune.best.objective)}${tune.best.feasible ? '' : ' (infeasible)'}, ${Object.entries(tune.best.values).map(([a, b]) => `${a} = ${fmt(b)}`).join(', ')}.` : '',
      v ? ` On fresh paths (seed ${v.seed}): ${fmt(v.objective)}; the constraints ${v.constraints_hold ? 'still hold' : 'do not hold'}.` : ''),
    plot, element('div', { class: 'table-wrap', tabindex: 0, role: 'region', 'aria-label': 'tuning evaluations' }, table));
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
