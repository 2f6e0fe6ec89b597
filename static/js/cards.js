// The cards and charts of the board (PlotBoard in plots.js): the five plots of the paper's
// figures for one run or an overlay, the phase plane and hysteresis loop, and for two runs
// their difference. A chart lists its series (a run's column, or `src` arrays), its bounds
// (horizontal lines), vmarks (vertical lines) and pmarks (points, such as a failure).
import { fmt, sub, words, getPath } from './util.js';
import { constants } from './api.js';

export const PALETTE = ['#1f6fd1', '#d9480f', '#2b8a3e', '#7048e8', '#c2255c', '#0c8599', '#8d6e00', '#495057'];
export const color = (k) => PALETTE[k % PALETTE.length];
const DASHES = [[], [8, 4], [2, 3], [10, 3, 2, 3]];

export const orderOf = (run) => (run.names || Object.keys(run.cols || {})).filter((s) => /^x\d+$/.test(s)).length || 1;

/** ±v as two dashed lines named ±name. */
export const boundPair = (v, name, stroke = '#c92a2a') => [{ v, stroke, label: `+${name} = ${fmt(v)}` }, { v: -v, stroke, label: `−${name} = −${fmt(v)}` }];
export const faultMark = (t) => ({ t, stroke: '#862e9c', width: 2, dash: [6, 4], label: `fault onset t_f = ${fmt(t)} s`, kind: 'fault' });

/** Card and chart definitions for a set of runs. */
export function defineCards(runs) {
  const multi = runs.length > 1;
  const n = Math.max(...runs.map(orderOf));
  // Later runs slightly see-through, so an earlier run under them stays visible.
  const rc = (r) => color(r) + (r ? 'c0' : '');
  // Run r's colour when several overlay, else the colour of signal k.
  const c = (r, k) => (multi ? rc(r) : color(k));
  const lab = (run, s) => (multi ? `${s} · ${run.label}` : s);
  const line = (r, col, label, stroke, extra = {}) => ({ r, col, label, stroke, width: 1.6, ...extra });
  const spec = (run) => run.spec || {};
  const earlyMarks = () => runs.flatMap((run, r) => {
    const ended = run.summary?.ended_at;
    if (!ended || ended.time == null) return [];
    const ch = ended.channel != null ? ` (${ended.reason === 'barrier_crossed' ? 'z' : 'x'}${sub(ended.channel)})` : '';
    return [{ t: ended.time, stroke: multi ? rc(r) : '#c92a2a', width: 2, dash: [], label: `${words(ended.reason || 'ended')}${ch} t=${fmt(ended.time, 4)} s`, kind: 'early' }];
  });
  const bound = (path, name) => () => {
    const out = [];
    const seen = new Set();
    runs.forEach((run, r) => {
      const v = getPath(spec(run), path);
      if (typeof v !== 'number' || seen.has(v)) return;
      seen.add(v);
      out.push(...boundPair(v, name, seen.size > 1 ? rc(r) : undefined));
    });
    return out;
  };
  const none = () => [];
  // The settling band ±b of SPEC 6.4 on z₁ and the settling time, when there is one run.
  const band = getPath(spec(runs[0]), 'sim.settling_band') ?? constants.fields['sim.settling_band']?.default;
  // One label for the pair: the two lines are close together on the ±kb₁ scale.
  const settleBand = () => (multi || typeof band !== 'number' ? [] : boundPair(band, 'settling band', '#237032').map((b, k) => ({ ...b, dash: [3, 3], label: k ? '' : `settling band ±${fmt(band)}` })));
  const settleMarks = () => runs.flatMap((run, r) => (run.summary?.settling_time == null ? [] : [{ t: run.summary.settling_time, stroke: multi ? rc(r) : '#237032', width: 1.5, dash: [3, 3], label: `settled t = ${fmt(run.summary.settling_time, 4)} s`, kind: 'settle' }]));
  // Where a run failed: the value that crossed its bound, on that signal's chart.
  const failAt = (reason, ch, sym) => () => runs.flatMap((run, r) => {
    const ended = run.summary?.ended_at;
    return ended && ended.reason === reason && ended.channel === ch && ended.value != null ? [{ t: ended.time, v: ended.value, stroke: multi ? rc(r) : '#c92a2a', label: `${sym}${sub(ch)} = ${fmt(ended.value, 4)}` }] : [];
  });
  const withV = runs.filter((run) => (run.names || Object.keys(run.cols || {})).includes('V'));

  const cards = [];
  cards.push({
    id: 'y', title: 'Output y and reference y_d', fig: 'figs. 2, 7',
    charts: [{
      ylabel: 'y',
      // y_d after y: drawn over it, dark and dashed, so the reference shows where y tracks it.
      series: [...runs.map((run, r) => line(r, 'x1', lab(run, 'y = x₁'), c(r, 0), { width: 2 })),
        line(0, 'yd', multi ? 'y_d' : 'y_d (reference)', '#212529', { dash: [5, 4], width: 1.6 })],
      bounds: none, vmarks: earlyMarks,
    }],
  });
  cards.push({
    id: 'z1', title: 'Tracking error z₁ and barrier ±kb₁', fig: `figs. 3, 8; below: z₂…zₙ${withV.length ? ', V' : ''}`,
    charts: [...Array.from({ length: n }, (_, i) => ({
      ylabel: `z${sub(i + 1)}`,
      series: runs.filter((run) => orderOf(run) > i).map((run) => line(runs.indexOf(run), `z${i + 1}`, lab(run, i ? `z${sub(i + 1)} = x${sub(i + 1)} − α${sub(i)}` : 'z₁ = y − y_d'),
        c(runs.indexOf(run), i), { width: i ? 1.6 : 2 })),
      bounds: i ? bound(`controller.kb[${i}]`, `kb${sub(i + 1)}`) : () => [...bound('controller.kb[0]', 'kb₁')(), ...settleBand()],
      vmarks: i ? earlyMarks : () => [...earlyMarks(), ...settleMarks()], pmarks: failAt('barrier_crossed', i + 1, 'z'),
      minor: i > 0,
    })), ...(withV.length ? [{
      // The barrier Lyapunov function of SPEC 6.4: it grows without bound as some |z_i| → kb_i.
      ylabel: 'V', minor: true, bounds: none, vmarks: earlyMarks,
      series: withV.map((run) => line(runs.indexOf(run), 'V', lab(run, 'V = Σ ¼ ln(kb⁴/(kb⁴ − z⁴))'), multi ? rc(runs.indexOf(run)) : '#5f3dc4')),
    }] : [])],
  });
  cards.push({
    id: 'x', title: 'States x_i and constraints ±kc_i', fig: 'figs. 4, 9',
    charts: Array.from({ length: n }, (_, i) => ({
      ylabel: `x${sub(i + 1)}`,
      series: runs.filter((run) => orderOf(run) > i).map((run) => line(runs.indexOf(run), `x${i + 1}`, lab(run, `x${sub(i + 1)}`), c(runs.indexOf(run), i), { width: 2 })),
      bounds: bound(`constraints.kc[${i}]`, `kc${sub(i + 1)}`), pmarks: failAt('state_violation', i + 1, 'x'),
      vmarks: () => [...earlyMarks(), ...runs.flatMap((run, r) => {
        const v = run.summary?.state_violation;
        if (!v || v.channel !== i + 1 || v.time == null) return [];
        return [{ t: v.time, stroke: multi ? rc(r) : '#e67700', width: 1.5, dash: [4, 3], label: `|x${sub(i + 1)}| ≥ kc at ${fmt(v.time, 4)} s`, kind: 'violation' }];
      })],
    })),
  });
  cards.push({
    id: 'theta', title: 'Adaptive parameters θ_i', fig: 'figs. 5, 10; one axis each',
    // One axis per θ_i: their scales differ by orders of magnitude (θ₁ ~ 1e-5 beside θ₂ ~ 1).
    charts: Array.from({ length: n }, (_, i) => ({
      ylabel: `θ${sub(i + 1)}`,
      series: runs.filter((run) => orderOf(run) > i).map((run) => line(runs.indexOf(run), `theta${i + 1}`, lab(run, `θ${sub(i + 1)}`),
        c(runs.indexOf(run), i), { dash: multi ? DASHES[runs.indexOf(run) % DASHES.length] : [], width: 1.8 })),
      bounds: none, vmarks: earlyMarks,
    })),
  });
  cards.push({
    id: 'u', title: 'Control v and plant input u', fig: 'figs. 6, 11',
    charts: [{
      ylabel: 'v, u',
      series: runs.flatMap((run, r) => [
        line(r, 'v', lab(run, 'v (controller)'), c(r, 0), { dash: multi ? [6, 3] : [], width: 1.4, show: !multi }),
        line(r, 'u', lab(run, 'u (after fault + hysteresis)'), c(r, 1), { width: 1.6 }),
        line(r, 'rho', lab(run, 'ρ (hysteresis output)'), c(r, 2), { dash: [2, 3], width: 1.2, show: false }),
      ]),
      bounds: none,
      vmarks: () => [...runs.flatMap((run, r) => {
        const onset = (o) => getPath(spec(o), 'actuator.fault.onset');
        const t = onset(run);
        if (typeof t !== 'number' || runs.slice(0, r).some((o) => onset(o) === t)) return [];
        return [faultMark(t)];
      }), ...earlyMarks()],
    }],
  });
  // Signal against signal: the phase plane and the hysteresis loop (all samples, no time axis).
  const xy = (id, title, fig, xc, yc, xlabel, ylabel, box) => cards.push({
    id, title, fig, kind: 'xy', xlabel, ylabel, box, charts: [],
    lines: runs.map((run, r) => ({ r, x: xc, y: yc, stroke: multi ? rc(r) : color(0), label: multi ? run.label : `${ylabel} against ${xlabel}` })),
  });
  if (n >= 2) {
    const kc = getPath(spec(runs[0]), 'constraints.kc') || [];
    xy('phase', 'Phase plane x₁–x₂', 'x₂ against x₁; box: ±kc', 'x1', 'x2', 'x₁', 'x₂', typeof kc[0] === 'number' && typeof kc[1] === 'number' ? [kc[0], kc[1]] : null);
  }
  xy('loop', 'Hysteresis loop v–u', 'plant input u against the control v', 'v', 'u', 'v', 'u');
  if (runs.length === 2) cards.push(diffCard(runs));
  return cards;
}

/** b − a on a's sample times (b linearly interpolated), where both runs have samples. */
function difference(a, b, col) {
  const ta = a.cols.t || [];
  const tb = b.cols.t || [];
  const ya = a.cols[col] || [];
  const yb = b.cols[col] || [];
  const y = new Array(ta.length).fill(null);
  let j = 0;
  for (let i = 0; i < ta.length; i++) {
    const t = ta[i];
    while (j < tb.length - 1 && tb[j + 1] < t) j++;
    if (!tb.length || t < tb[0] || t > tb[tb.length - 1] || ya[i] == null) continue;
    const k = Math.min(j + 1, tb.length - 1);
    const w = tb[k] > tb[j] ? (t - tb[j]) / (tb[k] - tb[j]) : 0;
    const v = yb[j] == null || yb[k] == null ? null : yb[j] + w * (yb[k] - yb[j]);
    y[i] = v == null ? null : v - ya[i];
  }
  return { t: ta, y };
}

/** The difference of two runs, signal by signal: second minus first. */
function diffCard(runs) {
  const [a, b] = runs;
  const chart = (col, name) => ({
    ylabel: `Δ${name}`, bounds: () => [{ v: 0, stroke: '#495057', label: '0', dash: [2, 3] }], vmarks: () => [],
    series: [{ r: 0, col: `Δ${col}`, src: difference(a, b, col), label: `${name} of 2nd − 1st`, stroke: color(3), width: 1.8 }],
  });
  return { id: 'diff', title: 'Difference of the two runs', fig: `${b.label} − ${a.label}, on the first run's times`, charts: [chart('z1', 'z₁'), chart('u', 'u')] };
}

