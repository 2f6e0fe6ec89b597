// The five plots of the paper's figures, drawn with uPlot (window.uPlot, loaded from
// /vendor/uplot). One board holds one or more runs; with several runs they overlay.
import { h, button, fmt, sub, download, words, getPath } from './util.js';

const uPlot = window.uPlot;
export const PALETTE = ['#1f6fd1', '#d9480f', '#2b8a3e', '#7048e8', '#c2255c', '#0c8599', '#8d6e00', '#495057'];
export const color = (k) => PALETTE[k % PALETTE.length];
const DASHES = [[], [8, 4], [2, 3], [10, 3, 2, 3]];

const orderOf = (run) => (run.names || Object.keys(run.cols || {})).filter((s) => /^x\d+$/.test(s)).length || 1;

/** ±v as two dashed lines named ±name. */
export const boundPair = (v, name, stroke = '#c92a2a') => [{ v, stroke, label: `+${name} = ${fmt(v)}` }, { v: -v, stroke, label: `−${name} = −${fmt(v)}` }];
export const faultMark = (t) => ({ t, stroke: '#862e9c', width: 2, dash: [6, 4], label: `fault onset t_f = ${fmt(t)} s`, kind: 'fault' });

/** Card and chart definitions for a set of runs. */
function defineCards(runs) {
  const multi = runs.length > 1;
  const n = Math.max(...runs.map(orderOf));
  // Later runs slightly see-through, so an earlier run under them stays visible.
  const rc = (r) => color(r) + (r ? 'c0' : '');
  // Run r's colour when several overlay, else the colour of signal k.
  const c = (r, k) => (multi ? rc(r) : color(k));
  const lab = (run, s) => (multi ? `${s} · ${run.label}` : s);
  const S = (r, col, label, stroke, extra = {}) => ({ r, col, label, stroke, width: 1.6, ...extra });
  const spec = (run) => run.spec || {};
  const earlyMarks = () => runs.flatMap((run, r) => {
    const e = run.summary?.ended_at;
    if (!e || e.time == null) return [];
    const ch = e.channel != null ? ` (${e.reason === 'barrier_crossed' ? 'z' : 'x'}${sub(e.channel)})` : '';
    return [{ t: e.time, stroke: multi ? rc(r) : '#c92a2a', width: 2, dash: [], label: `${words(e.reason || 'ended')}${ch} t=${fmt(e.time, 4)} s`, kind: 'early' }];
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
  const withV = runs.filter((run) => (run.names || Object.keys(run.cols || {})).includes('V'));

  const cards = [];
  cards.push({
    id: 'y', title: 'Output y and reference y_d', fig: 'figs. 2, 7',
    charts: [{
      ylabel: 'y',
      series: [S(0, 'yd', multi ? 'y_d' : 'y_d (reference)', '#212529', { dash: [6, 4], width: 1.4 }),
        ...runs.map((run, r) => S(r, 'x1', lab(run, 'y = x₁'), c(r, 0), { width: 2 }))],
      bounds: none, vmarks: earlyMarks,
    }],
  });
  cards.push({
    id: 'z1', title: 'Tracking error z₁ and barrier ±kb₁', fig: `figs. 3, 8; below: z₂…zₙ${withV.length ? ', V' : ''}`,
    charts: [...Array.from({ length: n }, (_, i) => ({
      ylabel: `z${sub(i + 1)}`,
      series: runs.filter((run) => orderOf(run) > i).map((run) => S(runs.indexOf(run), `z${i + 1}`, lab(run, i ? `z${sub(i + 1)} = x${sub(i + 1)} − α${sub(i)}` : 'z₁ = y − y_d'),
        c(runs.indexOf(run), i), { width: i ? 1.6 : 2 })),
      bounds: bound(`controller.kb[${i}]`, `kb${sub(i + 1)}`), vmarks: earlyMarks,
      minor: i > 0,
    })), ...(withV.length ? [{
      // The barrier Lyapunov function of SPEC 6.4: it grows without bound as some |z_i| → kb_i.
      ylabel: 'V', minor: true, bounds: none, vmarks: earlyMarks,
      series: withV.map((run) => S(runs.indexOf(run), 'V', lab(run, 'V = Σ ¼ ln(kb⁴/(kb⁴ − z⁴))'), multi ? rc(runs.indexOf(run)) : '#5f3dc4')),
    }] : [])],
  });
  cards.push({
    id: 'x', title: 'States x_i and constraints ±kc_i', fig: 'figs. 4, 9',
    charts: Array.from({ length: n }, (_, i) => ({
      ylabel: `x${sub(i + 1)}`,
      series: runs.filter((run) => orderOf(run) > i).map((run) => S(runs.indexOf(run), `x${i + 1}`, lab(run, `x${sub(i + 1)}`), c(runs.indexOf(run), i), { width: 2 })),
      bounds: bound(`constraints.kc[${i}]`, `kc${sub(i + 1)}`),
      vmarks: () => [...earlyMarks(), ...runs.flatMap((run, r) => {
        const v = run.summary?.state_violation;
        if (!v || v.channel !== i + 1 || v.time == null) return [];
        return [{ t: v.time, stroke: multi ? rc(r) : '#e67700', width: 1.5, dash: [4, 3], label: `|x${sub(i + 1)}| ≥ kc at ${fmt(v.time, 4)} s`, kind: 'violation' }];
      })],
    })),
  });
  cards.push({
    id: 'theta', title: 'Adaptive parameters θ_i', fig: 'figs. 5, 10',
    charts: [{
      ylabel: 'θ',
      series: runs.flatMap((run, r) => Array.from({ length: orderOf(run) }, (_, i) => S(r, `theta${i + 1}`, lab(run, `θ${sub(i + 1)}`),
        c(r, i), { dash: multi ? DASHES[i % DASHES.length] : [], width: 1.8 }))),
      bounds: none, vmarks: earlyMarks,
    }],
  });
  cards.push({
    id: 'u', title: 'Control v and plant input u', fig: 'figs. 6, 11',
    charts: [{
      ylabel: 'v, u',
      series: runs.flatMap((run, r) => [
        S(r, 'v', lab(run, 'v (controller)'), c(r, 0), { dash: multi ? [6, 3] : [], width: 1.4, show: !multi }),
        S(r, 'u', lab(run, 'u (after fault + hysteresis)'), c(r, 1), { width: 1.6 }),
        S(r, 'rho', lab(run, 'ρ (hysteresis output)'), c(r, 2), { dash: [2, 3], width: 1.2, show: false }),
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
  return cards;
}

export class PlotBoard {
  constructor(root, { big = false } = {}) {
    // zoom: the shared [min, max] of t, null for the full range.
    Object.assign(this, { root, big, cards: [], runs: [], zoom: null, applying: false, pending: false, redraws: 0, redrawTimes: [] });
    new ResizeObserver(() => this.resize()).observe(root);
  }

  destroy() {
    for (const c of this.allCharts()) c.u.destroy();
    this.extra?.destroy(); // a chart of another kind (convergence.js)
    this.extra = null;
    this.cards = [];
    this.root.replaceChildren();
  }

  allCharts() { return this.cards.flatMap((c) => c.charts); }

  /** Upper end of the time axis: t_end, or just past an early end when every run stopped early. */
  tMax() {
    let tEnd = 0;
    let allEarly = this.runs.length > 0;
    let lastT = 0;
    for (const run of this.runs) {
      const te = run.spec?.sim?.t_end;
      if (typeof te === 'number') tEnd = Math.max(tEnd, te);
      const t = run.cols?.t || [];
      if (t.length) lastT = Math.max(lastT, t[t.length - 1]);
      if (!(run.final && run.summary?.ended_at)) allEarly = false;
    }
    if (allEarly && lastT > 0) return Math.min(tEnd || Infinity, lastT * 1.15 + 0.05);
    return Math.max(tEnd, lastT) || 1;
  }

  setRuns(runs) {
    this.destroy();
    this.runs = runs;
    this.zoom = null;
    // A run may bring its own cards (the ensemble bands, ensemble.js).
    this.cards = runs[0]?.cards ? runs[0].cards() : defineCards(runs);
    const width = this.chartWidth();
    for (const card of this.cards) {
      const body = h('div', { class: 'card-body' });
      const pngBtn = button('small', { title: 'Save this plot as PNG', onclick: () => this.savePng(card) }, 'PNG');
      card.el = h('section', { class: 'card plot-card', dataset: { plot: card.id } },
        h('header', { class: 'card-head' }, h('h3', null, card.title), h('span', { class: 'fig' }, card.fig), pngBtn),
        body);
      this.root.append(card.el);
      for (const chart of card.charts) {
        chart.el = h('div', { class: 'chart' });
        body.append(chart.el);
        chart.static = null;
        chart.u = new uPlot(this.options(chart, width, this.chartHeight(card, chart)), this.chartData(chart), chart.el);
      }
    }
    this.redrawNow();
  }

  chartWidth() { const b = this.root.querySelector('.card-body'); return Math.max(320, b ? b.clientWidth : this.root.clientWidth - 34); }

  /** Charts share a card's height: minor ones (z₂…zₙ) and several in a card are lower. */
  chartHeight(card, chart) {
    const count = chart.minor ? 3 : card.id === 'z1' ? 1 : card.charts.length;
    // A projector shows two charts with their legends at once, down to 720 px of height.
    const base = this.big ? Math.max(170, Math.min(330, Math.floor((innerHeight - 250) / 2))) : 250;
    return Math.round(base * (count > 2 ? 0.7 : count > 1 ? 0.86 : 1));
  }

  options(chart, width, height) {
    const big = this.big;
    const font = `${big ? 17 : 12}px system-ui, sans-serif`;
    const labelFont = `600 ${big ? 18 : 13}px system-ui, sans-serif`;
    const axis = { stroke: '#343a40', font, labelFont, grid: { stroke: '#e9ecef', width: 1 }, ticks: { stroke: '#ced4da', width: 1 } };
    const board = this;
    return {
      width, height, bands: chart.bands,
      cursor: { sync: { key: 'backstep', setSeries: false }, drag: { x: true, y: false, setScale: true }, points: { size: big ? 9 : 6 } },
      legend: { live: true },
      scales: {
        x: { time: false, range: (u, min, max) => this.xRange(u, min, max) },
        y: { range: (u, min, max) => this.yRange(chart, min, max) },
      },
      axes: [
        { ...axis, label: 't (s)', size: big ? 56 : 44 },
        { ...axis, label: chart.ylabel, size: big ? 78 : 62, space: big ? 34 : 26, values: (u, vals) => vals.map((v) => fmt(v, 3)) },
      ],
      series: [
        { label: 't', value: (u, v) => (v == null ? '—' : `${v.toFixed(2)} s`) },
        ...chart.series.map((s) => ({
          label: s.label, stroke: s.stroke, width: (big ? 1.4 : 1) * s.width, dash: s.dash?.length ? s.dash : undefined,
          spanGaps: true, points: { show: false }, show: s.show !== false,
          value: (u, v) => (v == null ? '—' : fmt(v, 5)),
        })),
      ],
      hooks: {
        draw: [(u) => board.drawMarks(u, chart)],
        setScale: [(u, key) => board.onScale(u, key)],
      },
    };
  }

  xRange(u, min, max) {
    const tm = this.tMax();
    if (min == null || max == null) return [0, tm];
    const d = u.data && u.data[0];
    if (d && d.length && min === d[0] && max === d[d.length - 1]) return [Math.min(min, 0), Math.max(max, tm)];
    return [min, max];
  }

  yRange(chart, min, max) {
    let lo = min;
    let hi = max;
    for (const b of chart.bounds()) {
      lo = lo == null ? b.v : Math.min(lo, b.v);
      hi = hi == null ? b.v : Math.max(hi, b.v);
    }
    if (lo == null || hi == null || !Number.isFinite(lo) || !Number.isFinite(hi)) return [-1, 1];
    if (hi - lo < 1e-12) { const a = Math.abs(hi) || 1; return [lo - 0.1 * a, hi + 0.1 * a]; }
    const pad = (hi - lo) * 0.08;
    return [lo - pad, hi + pad];
  }

  onScale(u, key) {
    if (key !== 'x' || this.applying) return;
    const { min, max } = u.scales.x;
    const full = min <= 1e-9 && max >= this.tMax() - 1e-9;
    this.zoom = full ? null : [min, max];
    this.applying = true;
    try {
      for (const c of this.allCharts()) {
        if (c.u === u) continue;
        c.u.setScale('x', this.zoom ? { min: this.zoom[0], max: this.zoom[1] } : { min: 0, max: this.tMax() });
      }
    } finally { this.applying = false; }
  }

  /** uPlot data for one chart: live arrays for a single run, a joined table for several. */
  chartData(chart) {
    if (this.runs.length === 1) {
      const cols = this.runs[0].cols;
      const t = cols.t || [];
      return [t, ...chart.series.map((s) => cols[s.col] || [])];
    }
    // Finished runs only: join once on the union of their times.
    return (chart.static ||= uPlot.join(chart.series.map((s) => { const cols = this.runs[s.r].cols; return [cols.t || [], cols[s.col] || []]; })));
  }

  /** Ask for a redraw on the next animation frame (many samples batches, one redraw). */
  dirty() {
    if (this.pending) return;
    this.pending = true;
    requestAnimationFrame(() => { this.pending = false; this.redrawNow(); });
  }

  redrawNow() {
    this.applying = true;
    try {
      for (const c of this.allCharts()) {
        const data = this.chartData(c);
        if (this.zoom) {
          c.u.setData(data, false);
          c.u.setScale('x', { min: this.zoom[0], max: this.zoom[1] });
        } else c.u.setData(data);
      }
    } finally { this.applying = false; }
    this.redraws++;
    this.redrawTimes.push(performance.now());
    if (this.redrawTimes.length > 120) this.redrawTimes.shift();
  }

  resize() {
    if (!this.cards.length) return;
    for (const card of this.cards) {
      const w = card.el.querySelector('.card-body').clientWidth;
      for (const c of card.charts) {
        const height = this.chartHeight(card, c);
        if (Math.abs(c.u.width - w) > 2 || c.u.height !== height) c.u.setSize({ width: Math.max(300, w), height });
      }
    }
  }

  drawMarks(u, chart) {
    const ctx = u.ctx;
    const { left, top, width, height } = u.bbox;
    const dpr = uPlot.pxRatio;
    const fontPx = Math.round((this.big ? 16 : 11) * dpr);
    const line = (m, x0, y0, x1, y1) => {
      ctx.strokeStyle = m.stroke;
      ctx.lineWidth = (m.width || 1.5) * dpr;
      ctx.setLineDash((m.dash || [7, 5]).map((d) => d * dpr));
      ctx.beginPath(); ctx.moveTo(x0, y0); ctx.lineTo(x1, y1); ctx.stroke();
    };
    // A label on a white box, left or right of x.
    const label = (m, x, y, right) => {
      const tw = ctx.measureText(m.label).width;
      ctx.fillStyle = 'rgba(255,255,255,0.85)';
      ctx.fillRect(right ? x - tw - 3 * dpr : x - 2 * dpr, y - dpr, tw + 5 * dpr, fontPx + 3 * dpr);
      ctx.fillStyle = m.stroke;
      ctx.textAlign = right ? 'right' : 'left';
      ctx.fillText(m.label, x, y);
    };
    ctx.save();
    ctx.beginPath();
    ctx.rect(left, top, width, height);
    ctx.clip();
    ctx.font = `600 ${fontPx}px system-ui, sans-serif`;
    ctx.textBaseline = 'top';
    for (const b of chart.bounds()) {
      const y = u.valToPos(b.v, 'y', true);
      line(b, left, y, left + width, y);
      // Inside the band: below the upper line, above the lower one.
      label(b, left + width - 7 * dpr, b.v >= 0 ? y + 3 * dpr : y - 3 * dpr - fontPx, true);
    }
    let k = 0;
    for (const m of chart.vmarks()) {
      const x = u.valToPos(m.t, 'x', true);
      if (x < left - 1 || x > left + width + 1) continue;
      line(m, x, top, x, top + height);
      const right = x + ctx.measureText(m.label).width + 10 * dpr > left + width;
      label(m, right ? x - 5 * dpr : x + 5 * dpr, top + (6 + k++ * (fontPx / dpr + 6)) * dpr, right);
    }
    ctx.restore();
  }

  /** Points per series, for tests and the status line. */
  stats() {
    return this.cards.map((card) => ({
      plot: card.id,
      charts: card.charts.map((c) => c.u.series.slice(1).map((s, i) => ({
        label: s.label,
        points: (c.u.data[i + 1] || []).reduce((acc, v) => acc + (v != null && Number.isFinite(v) ? 1 : 0), 0),
      }))),
    }));
  }

  /** Redraw everything `frames` times (uPlot draws in a microtask); answers ms per full redraw. */
  async bench(frames = 20) {
    let total = 0;
    for (let i = 0; i < frames; i++) {
      const t0 = performance.now();
      this.redrawNow();
      await new Promise((r) => setTimeout(r, 0));
      total += performance.now() - t0;
    }
    return total / frames;
  }

  savePng(card) {
    const dpr = uPlot.pxRatio;
    const big = this.big;
    const pad = 16 * dpr;
    const rowH = (big ? 22 : 18) * dpr;
    // Per chart: its canvas and the legend of its visible series, three to a row.
    const parts = card.charts.map((c) => ({ u: c.u, cv: c.u.ctx.canvas, legend: c.u.series.slice(1).filter((s) => s.show) }));
    for (const p of parts) p.h = p.cv.height + rowH * Math.ceil(p.legend.length / 3) + 8 * dpr;
    const w = Math.max(...parts.map((p) => p.cv.width)) + 2 * pad;
    const out = h('canvas', { width: w, height: 2 * pad + (big ? 30 : 24) * dpr + parts.reduce((a, p) => a + p.h, 0) });
    const ctx = out.getContext('2d');
    ctx.fillStyle = '#fff';
    ctx.fillRect(0, 0, w, out.height);
    ctx.fillStyle = '#212529';
    ctx.font = `600 ${(big ? 20 : 16) * dpr}px system-ui, sans-serif`;
    ctx.textBaseline = 'top';
    ctx.fillText(`${card.title} — ${this.runs.map((r) => r.label).join('  vs  ')}`, pad, pad);
    let y = pad + (big ? 30 : 24) * dpr;
    ctx.font = `${(big ? 15 : 12) * dpr}px system-ui, sans-serif`;
    ctx.textBaseline = 'middle';
    for (const { u, cv, legend, h: ph } of parts) {
      ctx.drawImage(cv, pad, y);
      legend.forEach((s, k) => {
        const x = pad + ((k % 3) * (w - 2 * pad)) / 3;
        const yy = y + cv.height + 4 * dpr + (Math.floor(k / 3) + 0.5) * rowH;
        ctx.strokeStyle = typeof s.stroke === 'function' ? s.stroke(u, u.series.indexOf(s)) : s.stroke;
        ctx.lineWidth = 3 * dpr;
        ctx.beginPath(); ctx.moveTo(x, yy); ctx.lineTo(x + 22 * dpr, yy); ctx.stroke();
        ctx.fillText(s.label, x + 28 * dpr, yy);
      });
      y += ph;
    }
    out.toBlob((blob) => download(`backstep-${card.id}-${this.runs.map((r) => String(r.id).slice(0, 8)).join('-')}.png`, blob), 'image/png');
  }
}
