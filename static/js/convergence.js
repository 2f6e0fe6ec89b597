// Convergence studies (SPEC 6.3): the levels table, the observed order, the extrapolated
// limit and the error estimate per metric, and |M(dt) − M∞| against dt on log-log axes.
import { logTicks, axisLabel } from './studyplot.js';
import { h, fmt } from './util.js';
import { metrics } from './tables.js';
import { color } from './plots.js';

const J = (v) => JSON.stringify(v ?? null);
const num = (text, data) => h('td', { class: 'num', dataset: data }, text);
const table = (id, head, body) => h('table', { class: 'metrics stats', id }, h('thead', null, h('tr', null, head.map((x) => h('th', null, x)))), h('tbody', null, body));

/** The study's metrics, in the service's display order, with their labels and help. */
function metricsOf(c) {
  const keys = Object.keys(c.levels[0]?.metrics || {});
  const all = metrics();
  const rank = (k) => { const i = all.findIndex((m) => m[0] === k); return i < 0 ? 99 : i; };
  return keys.sort((a, b) => rank(a) - rank(b)).map((k) => all[rank(k)] || [k, k, '']);
}

export function renderConvergence(c, spec) {
  const ms = metricsOf(c);
  const dt = spec?.sim?.dt ?? c.levels[0]?.dt;
  const cdt = spec?.sim?.control_dt;
  const levels = table('conv-levels', ['level', 'dt (s)', 'steps', ...ms.map((m) => h('span', { title: m[2] }, m[1])), 'strong error', 'completed'],
    c.levels.map((l, i) => h('tr', { dataset: { level: i, dt: J(l.dt) } }, num(i), num(fmt(l.dt, 6), { k: 'dt' }), num(l.steps, { k: 'steps' }),
      ms.map(([k]) => num(fmt(l.metrics[k], 6), { k, value: J(l.metrics[k]) })),
      num(l.strong_error == null ? '— (reference)' : fmt(l.strong_error, 4), { k: 'strong_error', value: J(l.strong_error) }),
      num(`${l.completed} / ${c.members}`, { k: 'completed', value: J(l.completed) }))));
  const per = table('conv-metrics', ['Metric', 'observed order p', 'extrapolated limit', 'from', `error estimate at dt = ${fmt(dt)}`],
    ms.map(([k, label, help]) => {
      const p = c.observed_order[k];
      const rich = c.extrapolation[k] === 'richardson';
      const e = c.error_estimate[k];
      return h('tr', { dataset: { metric: k } }, h('th', { title: help }, label),
        num(p == null ? 'not observed' : fmt(p, 3), { k: 'order', value: J(p) }),
        num(fmt(c.extrapolated[k], 7), { k: 'extrapolated', value: J(c.extrapolated[k]) }),
        h('td', { dataset: { k: 'method', value: c.extrapolation[k] } }, rich ? 'Richardson' : h('span', { class: 'fin' }, 'finest', h('span', { class: 'muted' }, ' (no stable order: the finest level’s value)'))),
        num(e == null ? '—' : `${fmt(100 * e, 3)} %`, { k: 'error', value: J(e) }));
    }));
  const m = c.members;
  return h('div', { class: 'table-wrap', tabindex: 0, role: 'region', 'aria-label': 'table' },
    h('p', { class: 'muted small' }, `${c.levels.length} step sizes on the same Brownian path${m > 1 ? `s, means over ${m} members` : ''}${cdt != null ? `; control_dt = ${cdt ? `${fmt(cdt)} s held at every level` : '0 (continuous-time)'}` : ''}. Strong error: RMS over members of |x(t_end) − x_finest(t_end)|.`),
    levels, h('h2', null, 'Order, limit and error per metric'),
    h('p', { class: 'muted small' }, 'Order from the three finest levels; the limit by Richardson extrapolation with that order where the two finest orders agree, else the finest level; the error is (|M(dt) − limit| + the limit’s error) / |limit| at the spec’s dt (SPEC 6.3).'),
    per);
}

/** The levels table as CSV: one row per level, its dt, steps, metrics, strong error and runs completed. */
export function levelsCsv(c) {
  const keys = metricsOf(c).map((m) => m[0]);
  const cell = (v) => (v == null ? '' : String(v));
  return [['level', 'dt', 'steps', ...keys, 'strong_error', 'completed'].join(','),
    ...c.levels.map((l, i) => [i, l.dt, l.steps, ...keys.map((k) => l.metrics[k]), l.strong_error, l.completed].map(cell).join(','))].join('\n') + '\n';
}

/** The log-log card of |M(dt) − M∞| for the two indices, into root; answers its uPlot (or null). */
export function errorPlot(root, c, big) {
  const keys = ['output_index', 'control_effort_index'].filter((k) => k in c.extrapolated);
  const label = Object.fromEntries(metrics().map((m) => [m[0], m[1]]));
  const lv = [...c.levels].sort((a, b) => a.dt - b.dt);
  const err = (l, k) => { const d = Math.abs(l.metrics[k] - c.extrapolated[k]); return d > 0 && Number.isFinite(d) ? d : null; };
  const data = [lv.map((l) => l.dt), ...keys.map((k) => lv.map((l) => err(l, k)))];
  const body = h('div', { class: 'card-body' });
  root.append(h('section', { class: 'card plot-card conv-plot', dataset: { plot: 'conv' } },
    h('header', { class: 'card-head' }, h('h3', null, '|M(dt) − M∞| against dt'), h('span', { class: 'fig' }, 'log-log; M∞ the extrapolated limit')), body));
  if (!data.slice(1).some((s) => s.some((v) => v != null))) {
    body.append(h('p', { class: 'muted' }, 'Every level equals the limit: nothing to draw on log axes.'));
    return null;
  }
  const font = `${big ? 17 : 12}px system-ui, sans-serif`;
  const axis = { stroke: '#343a40', font, labelFont: `600 ${font}`, grid: { stroke: '#e9ecef', width: 1 }, values: (u, vs) => vs.map((v) => (v == null ? '' : fmt(v, 2))) };
  return new window.uPlot({
    width: Math.min(640, Math.max(320, root.clientWidth - 34)), height: big ? 320 : 240,
    scales: { x: { time: false, distr: 3 }, y: { distr: 3 } },
    // Five ticks an axis (uPlot's own log ticks are the decades: one over a short range).
    axes: [{ ...axis, label: axisLabel('dt (s)', true), splits: logTicks, filter: (u, splits) => splits }, { ...axis, label: axisLabel('|M(dt) − M∞|', true), size: big ? 84 : 66, splits: logTicks, filter: (u, splits) => splits }],
    series: [{ label: 'dt', value: (u, v) => (v == null ? '—' : `${fmt(v, 4)} s`) },
      ...keys.map((k, i) => {
        const p = c.observed_order[k];
        return { label: `${label[k] || k}${p == null ? ' (finest)' : ` (p = ${fmt(p, 3)})`}`, stroke: color(i), width: 2, spanGaps: true, points: { show: true, size: 7 }, value: (u, v) => fmt(v, 4) };
      })],
  }, data, body);
}
