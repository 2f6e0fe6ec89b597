// The board of plots, drawn with uPlot (window.uPlot, loaded from /vendor/uplot): one or more
// runs (several overlay), min/max decimation to the pixel columns with full resolution on
// zoom, per-plot y fit, two measurement cursors, XY cards, and SVG / high-resolution PNG export.
import { element, button, fmt, download } from './util.js';
import { defineCards } from './cards.js';
import { decimate, indexRange, nearest, Decimator } from './decimate.js';
import { cardSvg, svgToPng, xySvg, extent } from './svg.js';

export { PALETTE, color, boundPair, faultMark } from './cards.js';
const uPlot = window.uPlot;


export class PlotBoard {
  constructor(root, { big = false } = {}) {
    // zoom: the shared [min, max] of t, null for the full range; cursors: times A and B.
    // later: the tasks that the end of a run still has to run (run.js).
    Object.assign(this, { root, big, legendRow: big ? 33 : 26, rowKnown: false, cards: [], runs: [], zoom: null, applying: false, pending: false, later: 0, perFrame: 1, redraws: 0, redrawTimes: [], cursors: { a: null, b: null }, lastMs: 0, lastAt: 0, lastXY: 0, showGhost: localStorage.getItem('backstep.ghost') !== '0' });
    // The root and each card body (one laid out anew by content-visibility changes width alone).
    (this.sized = new ResizeObserver(() => this.resize())).observe(root);
    // While a run streams only the charts on screen are drawn; one scrolled into view catches up.
    this.seen = new IntersectionObserver((entries) => {
      for (const e of entries) {
        const chart = e.target.chart;
        if (!chart) continue;
        chart.visible = e.isIntersecting;
        if (chart.visible && chart.make) { this.inFrame(() => chart.make?.()); continue; }
        // Stale, or new samples wait for a round: drawn in a frame of its own.
        if (chart.visible && (chart.stale || this.pending)) this.inFrame(() => { if (chart.u && (chart.stale || this.pending)) this.updateChart(chart); });
      }
    }, { rootMargin: '100px' });
  }

  /** fn() in the next frame no other chart is made or drawn in: one a frame, whoever asks. */
  inFrame(fn) {
    requestAnimationFrame((ts) => {
      if (this.frameTs === ts) { this.inFrame(fn); return; }
      this.frameTs = ts;
      fn();
    });
  }

  /** One chart made and dropped while the page is idle, to compile uPlot's code. */
  warm() {
    const t = Array.from({ length: 400 }, (_, i) => i / 100);
    const chart = { ylabel: 'y', series: [{ label: 'y', stroke: '#000', width: 1 }], bounds: () => [], vmarks: () => [] };
    this.applying = true;
    try { const u = new uPlot(this.options(chart, 600, 200), [t, t.map(Math.sin)], element('div')); u.batch(() => {}); u.destroy(); } finally { this.settle(); }
  }

  destroy() {
    this.pending = false;
    this.making = 0;
    this.root.classList.remove('waiting');
    this.seen.disconnect();
    this.sized.disconnect();
    this.sized.observe(this.root);
    for (const c of this.allCharts()) c.u.destroy();
    this.extra?.destroy(); // a chart of another kind (convergence.js)
    this.extra = null;
    this.cards = [];
    this.root.replaceChildren();
  }

  /** The charts made so far. */
  allCharts() { return this.cards.flatMap((c) => c.charts).filter((c) => c.u); }

  /** Upper end of the time axis: t_end, or just past the end when every run stopped early. */
  tMax() {
    let tEnd = 0;
    let allEarly = this.runs.length > 0;
    let last = 0;
    for (const run of this.runs) {
      const te = run.spec?.sim?.t_end;
      if (typeof te === 'number') tEnd = Math.max(tEnd, te);
      const t = run.cols?.t || [];
      if (t.length) last = Math.max(last, t[t.length - 1]);
      const e = run.final && run.summary?.ended_at;
      if (e) last = Math.max(last, e.time || 0); else allEarly = false;
    }
    if (allEarly && last > 0) return Math.min(tEnd || Infinity, last * 1.15);
    return Math.max(tEnd, last) || 1;
  }

  setRuns(runs) {
    // A run may bring its own cards (the ensemble bands, ensemble.js).
    const cards = runs[0]?.cards ? runs[0].cards() : defineCards(runs);
    if (this.reuse(cards, runs)) return;
    this.destroy();
    this.runs = runs;
    this.zoom = null;
    this.cursors = { a: null, b: null };
    this.rowKnown = false;
    this.builtBig = this.big;
    this.cards = cards;
    const width = this.chartWidth();
    const make = [];
    for (const card of this.cards) {
      const body = element('div', { class: 'card-body' });
      this.sized.observe(body);
      const tools = [
        card.kind === 'xy' ? null : button('small', { title: 'Fit the y axis to the data (or show the bounds again)', 'aria-pressed': String(!!card.charts?.[0]?.fit), onclick: (ev) => this.toggleFit(card, ev.currentTarget) }, 'Fit y'),
        button('small', { title: 'Save this plot as PNG at three times the screen resolution', onclick: () => this.save(card, 'png') }, 'PNG'),
        button('small', { title: 'Save this plot as SVG (vector)', onclick: () => this.save(card, 'svg') }, 'SVG'),
      ];
      card.el = element('section', { class: 'card plot-card', dataset: { plot: card.id } },
        element('header', { class: 'card-head' }, element('h3', null, card.title), element('span', { class: 'fig' }, card.fig), element('span', { class: 'tools' }, tools)),
        body);
      this.root.append(card.el);
      if (card.kind === 'xy') {
        card.box = card.box || null;
        card.body = body;
        body.style.minHeight = `${this.xyHeight(width)}px`;
        continue;
      }
      for (const chart of card.charts) {
        chart.el = element('div', { class: 'chart' });
        chart.el.chart = chart;
        chart.visible = true;
        this.seen.observe(chart.el);
        chart.readout = element('div', { class: 'readout small', 'aria-live': 'polite' });
        body.append(chart.el, chart.readout);
        chart.static = null;
        chart.u = null;
        const height = this.chartHeight(card, chart);
        this.holdPlace(chart, height);
        make.push(chart);
        chart.make = () => {
          chart.make = null;
          this.applying = true; // the first scales are no zoom
          // Its size now (made later, it follows any resize since), empty; then drawn at once,
          // decimated to its plotting width.
          try { chart.u = new uPlot(this.options(chart, this.chartWidth(), this.chartHeight(card, chart)), [[], ...chart.series.map(() => [])], chart.el); chart.u.batch(() => {}); } finally { this.settle(); }
          this.updateChart(chart);
          // Series with legend: false (a band's edges) keep out of the legend.
          const rows = chart.u.root.querySelectorAll('.u-legend .u-series');
          chart.series.forEach((x, i) => { if (x.legend === false && rows[i + 1]) rows[i + 1].style.display = 'none'; });
          const row = !this.rowKnown && rows[0]?.getBoundingClientRect().height;
          if (row) {
            this.rowKnown = true;
            if (row !== this.legendRow) { this.legendRow = row; for (const k of this.cards) for (const c of k.charts || []) if (c.el) this.holdPlace(c, c.u ? c.u.height : this.chartHeight(k, c)); }
          }
          chart.u.over.addEventListener('click', (ev) => this.placeCursor(chart, ev));
        };
      }
    }
    // The charts are made one a frame, each drawn with its data as it is made; busy() until the
    // last. While a run streams, one off screen is made as it comes into view or at the end.
    this.making = make.length;
    const step = () => {
      if (this.cards !== cards) return;
      const live = this.runs.some((r) => !r.final);
      const next = make.find((c) => c.make && (c.visible || !live));
      next?.make();
      if (next && make.some((c) => c.make)) { this.inFrame(step); return; }
      this.making = 0;
      this.finishRedraw(performance.now());
    };
    if (make.length) requestAnimationFrame(() => this.inFrame(step)); else this.finishRedraw(performance.now());
  }

  /** A new single run opens: the charts stay, dimmed, until its stream names its columns (setRuns). */
  wait() { this.round = (this.round || 0) + 1; this.pending = false; this.root.classList.add('waiting'); }

  /**
   * A single run whose plots are those on the board (the same cards, charts and series: the
   * same plant run again) takes its charts, cleared: no chart is made while it streams.
   */
  reuse(cards, runs) {
    this.root.classList.remove('waiting');
    const old = this.cards;
    const sig = (c) => JSON.stringify([c.id, c.kind, c.title, c.fig, c.xlabel, c.ylabel, (c.charts || []).map((x) => [x.ylabel, x.minor, x.series]), (c.lines || []).map((l) => [l.x, l.y, l.label])]);
    if (runs.length !== 1 || runs[0].cards || this.runs.length !== 1 || this.runs[0].cards || this.builtBig !== this.big || old.length !== cards.length || cards.some((c, i) => sig(c) !== sig(old[i]))) return false;
    old.forEach((o, i) => {
      Object.assign(o, { lines: cards[i].lines, box: cards[i].box ?? null });
      o.charts.forEach((c, k) => Object.assign(c, cards[i].charts[k], { dec: null, static: null, drawn: null, stale: true }));
    });
    Object.assign(this, { runs, zoom: null, cursors: { a: null, b: null }, xyKey: null, lastMs: 0 });
    this.updateReadouts();
    this.dirty();
    return true;
  }

  /**
   * A chart's place: its canvas and one legend row (legendRow, measured on a board's first
   * chart), kept before and after it is made, as is an XY card's: a page whose height changes
   * repaints the whole form in the frames that draw.
   */
  holdPlace(chart, height) { chart.el.style.minHeight = `${height + this.legendRow}px`; }

  xyHeight(w) { return Math.min(Math.max(280, w), this.big ? 420 : 340); }

  /** A series' line width: one device pixel while a run streams (10x quicker to rasterise), but on a projector. */
  lineWidth(s) { return this.big ? 1.4 * s.width : this.runs.some((r) => !r.final) ? 1 / uPlot.pxRatio : s.width; }

  chartWidth() { const b = this.root.querySelector('.card-body'); return Math.max(300, b ? b.clientWidth : this.root.clientWidth - 34); }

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
          label: s.label, stroke: s.stroke, width: this.lineWidth(s), dash: s.dash?.length ? s.dash : undefined,
          // A run with very few samples (down to one) still shows them, as dots.
          spanGaps: true, points: { show: (u) => u.data[0].length < 4, size: big ? 9 : 7 }, show: s.show !== false,
          value: (u, v) => (v == null ? '—' : fmt(v, 5)),
        })),
      ],
      hooks: {
        drawClear: [(u) => board.drawGhost(u, chart)],
        draw: [(u) => board.drawMarks(u, chart)],
        setScale: [(u, key) => board.onScale(u, key)],
      },
    };
  }

  xRange(u, min, max) {
    const tm = this.tMax();
    if (min == null || max == null) return [0, tm];
    const d = u.data && u.data[0];
    // The data's own extent (setData, double-click): the full range, or the zoom.
    if (d && d.length && min === d[0] && max === d[d.length - 1]) return this.applying && this.zoom ? this.zoom : [Math.min(min, 0), Math.max(max, tm)];
    return [min, max];
  }

  /** The data range, widened to the bounds unless the chart fits y to its data alone. */
  yRange(chart, min, max) {
    let lo = min;
    let hi = max;
    const extra = [...(chart.fit ? [] : chart.bounds()), ...(chart.pmarks ? chart.pmarks() : []), ...this.ghostExtent(chart)];
    for (const b of extra) {
      lo = lo == null ? b.v : Math.min(lo, b.v);
      hi = hi == null ? b.v : Math.max(hi, b.v);
    }
    if (lo == null || hi == null || !Number.isFinite(lo) || !Number.isFinite(hi)) return [-1, 1];
    if (hi - lo < 1e-12 * Math.max(1, Math.abs(hi))) { const a = Math.abs(hi) || 1; return [lo - 0.1 * a, hi + 0.1 * a]; }
    const pad = (hi - lo) * 0.08;
    return [lo - pad, hi + pad];
  }

  toggleFit(card, btn) {
    const on = !card.charts[0]?.fit;
    for (const c of card.charts) c.fit = on;
    btn.setAttribute('aria-pressed', String(on));
    this.redrawNow();
  }

  /** uPlot sets its scales in a microtask after setData or a new chart: those are no zoom. */
  settle() { queueMicrotask(() => { this.applying = false; }); }

  onScale(u, key) {
    if (key !== 'x' || this.applying) return;
    const { min, max } = u.scales.x;
    const full = min <= 1e-9 && max >= this.tMax() - 1e-9;
    const zoom = full ? null : [min, max];
    // uPlot sets the scale of a new chart or new data too: only a change of range redraws.
    if (String(zoom) === String(this.zoom)) return;
    this.zoom = zoom;
    // Full resolution inside the new range: the charts are cut and decimated anew.
    requestAnimationFrame(() => this.redrawNow());
  }

  /** The chart's columns: a single run's own, or several runs joined on the union of their times. */
  rawData(chart) {
    if (this.runs.length === 1 && !chart.series.some((s) => s.src)) {
      const cols = this.runs[0].cols;
      return [cols.t || [], ...chart.series.map((s) => cols[s.col] || [])];
    }
    return (chart.static ||= uPlot.join(chart.series.map((s) => {
      if (s.src) return [s.src.t, s.src.y];
      // A chart of a board whose runs were just replaced (a new view right after load).
      const cols = this.runs[s.r]?.cols || {};
      return [cols.t || [], cols[s.col] || []];
    })));
  }

  /** What uPlot draws: the visible range of the data, min/max-decimated to its pixel columns. */
  chartData(chart) {
    const raw = this.rawData(chart);
    const t = raw[0];
    const px = Math.max(50, Math.round(chart.u?.bbox.width / uPlot.pxRatio || 600));
    // Two pixel columns a bucket while a run streams (half the segments), one at its end.
    const buckets = !this.zoom && this.runs.some((r) => !r.final) ? Math.max(50, Math.round(px / 2)) : px;
    const tEnd = this.runs[0]?.spec?.sim?.t_end;
    // A single run's full range: fixed buckets over [0, t_end], fed the new samples only.
    if (!this.zoom && this.runs.length === 1 && !chart.static && tEnd > 0 && (!t.length || t[t.length - 1] <= tEnd)) {
      if (chart.dec?.buckets !== buckets) chart.dec = new Decimator(tEnd, buckets);
      return chart.dec.update(raw);
    }
    const [i0, i1] = this.zoom ? indexRange(t, this.zoom[0], this.zoom[1]) : [0, t.length];
    return decimate(raw, i0, i1, buckets);
  }

  /**
   * Ask for a redraw while samples stream in (many batches, one redraw): the charts on screen,
   * one a frame (perFrame). A new round waits three times the last one's wall time, so that
   * drawing takes at most a quarter of the page's time.
   */
  dirty(all = false) {
    if (this.pending && !all) { this.again = true; return; }
    this.pending = true;
    this.again = false;
    const round = (this.round = (this.round || 0) + 1);
    // At most a second between rounds, however slow the last one was on a loaded machine.
    const wait = all ? 0 : Math.min(1000, Math.max(0, this.lastAt + 3 * this.lastMs - performance.now()));
    const queue = [];
    let start = 0;
    const step = () => {
      if (this.round !== round || !this.pending) return;
      const t0 = performance.now();
      if (!start) {
        start = t0;
        const charts = this.allCharts();
        // A chart already drawn from these very samples is left as it is (no canvas to copy).
        const key = this.drawKey();
        for (const c of charts) if (!c.visible) c.stale = true; else if (c.drawn !== key || c.want) queue.push(c);
        if (all) queue.push(...charts.filter((c) => !c.visible && (c.drawn !== key || c.want)), ...this.cards.flatMap((k) => k.charts || []).filter((c) => c.make));
      }
      let n = 0;
      while (queue.length && (n === 0 || (n < this.perFrame && performance.now() - t0 < 8))) { const c = queue.shift(); if (c.make) c.make(); else this.updateChart(c); n++; }
      if (queue.length) { this.inFrame(step); return; }
      const done = () => { this.pending = false; this.finishRedraw(start, true); if (this.again) this.dirty(); };
      // The XY cards, when due, get a frame each, their widths read before any is changed.
      if (!this.xyDue(t0)) { done(); return; }
      const xy = this.xyCards();
      const next = () => { if (this.round !== round) return; if (xy.length) { this.drawXY([xy.shift()]); this.inFrame(next); } else done(); };
      this.inFrame(next);
    };
    setTimeout(() => this.inFrame(step), wait);
  }

  /** Every chart, those on screen first, one a frame (the end of a run, a resize). */
  redrawAll() { this.dirty(true); }

  /** A redraw is under way (the tests wait for the page to have drawn what it has). */
  busy() { return this.pending || this.making > 0 || this.later > 0; }

  /** What a chart drawn by a round depends on: the runs, their samples and ends, the zoom. */
  drawKey() {
    const end = (s) => (s ? `${s.ended_at?.time}/${s.state_violation?.time}` : '-');
    return `${this.runs.map((r) => `${r.id}:${r.samples}:${r.final}:${end(r.summary)}`)}|${this.zoom}`;
  }

  updateChart(c) {
    if (!c || !c.u) return;
    c.stale = false;
    c.drawn = this.drawKey();
    const want = c.want;
    c.want = null;
    // A new size is taken first (its plotting width decides the decimation).
    if (want && (Math.abs(c.u.width - want.width) > 2 || c.u.height !== want.height)) { c.u.batch(() => c.u.setSize(want)); this.holdPlace(c, want.height); }
    c.series.forEach((s, i) => { c.u.series[i + 1].width = this.lineWidth(s); });
    this.applying = true;
    try {
      const data = this.chartData(c);
      c.u.batch(() => {
        if (this.zoom) {
          c.u.setData(data, false);
          c.u.setScale('x', { min: this.zoom[0], max: this.zoom[1] });
        } else {
          c.u.setData(data);
          // One sample has no extent of its own: uPlot would make up one.
          if (data[0].length < 2) c.u.setScale('x', { min: 0, max: this.tMax() });
        }
      });
    } finally { this.settle(); }
    const card = this.cards.find((k) => k.charts?.includes(c));
    if (card) this.markDrawn(card);
  }

  /**
   * Says that a card shows every sample on the board: `data-drawn` on the card is the
   * runs' sample counts ("5001", or "5001,5001" for an overlay), and the event
   * `backstep:drawn` (bubbling, detail {plot, samples}) is sent. Tests wait for it.
   */
  markDrawn(card) {
    if (!card.el) return;
    const samples = this.runs.map((r) => r.samples).join(',');
    if (card.kind !== 'xy') {
      const key = this.drawKey();
      if (!card.charts.length || card.charts.some((c) => !c.u || c.make || c.drawn !== key)) return;
    }
    if (card.el.dataset.drawn === samples) return;
    card.el.dataset.drawn = samples;
    card.el.dispatchEvent(new CustomEvent('backstep:drawn', { bubbles: true, detail: { plot: card.id, samples } }));
  }

  /** Every chart at once (a new run, a zoom, the end of a run). */
  redrawNow() {
    this.pending = false;
    this.round = (this.round || 0) + 1;
    const t0 = performance.now();
    for (const c of this.allCharts()) this.updateChart(c);
    this.finishRedraw(t0);
  }

  /** The XY cards are redrawn when there are new samples, at most twice a second while streaming. */
  xyDue(t0) {
    const key = this.runs.map((r) => r.samples).join() + this.root.clientWidth;
    if (key === this.xyKey || (!this.runs.every((r) => r.final) && t0 - this.lastXY <= 500)) return false;
    this.xyKey = key;
    this.lastXY = t0;
    return true;
  }

  finishRedraw(t0, xyDone = false) {
    if (!xyDone && this.xyDue(t0)) this.drawXY();
    this.updateReadouts();
    this.redraws++;
    this.lastAt = performance.now();
    this.lastMs = this.lastAt - t0;
    this.redrawTimes.push(this.lastAt);
    if (this.redrawTimes.length > 120) this.redrawTimes.shift();
  }

  /** The XY cards with the width each is drawn at. */
  xyCards() { return this.cards.filter((c) => c.kind === 'xy').map((card) => ({ card, w: Math.max(280, card.body.clientWidth || 500) })); }

  /** The XY cards: every run's signal y against signal x, at most 2000 points a line (500 while streaming). */
  drawXY(xy = this.xyCards()) {
    const most = this.runs.every((r) => r.final) ? 2000 : 500;
    for (const { card, w } of xy) {
      const lines = card.lines.map((l) => {
        const cols = this.runs[l.r]?.cols || {};
        const xs = cols[l.x] || [];
        const ys = cols[l.y] || [];
        const step = Math.max(1, Math.ceil(xs.length / most));
        const px = [];
        const py = [];
        for (let i = 0; i < xs.length; i += step) { px.push(xs[i]); py.push(ys[i]); }
        if (xs.length && (xs.length - 1) % step) { px.push(xs.at(-1)); py.push(ys.at(-1)); }
        return { xs: px, ys: py, stroke: l.stroke, width: this.big ? 2.2 : 1.5, label: l.label };
      });
      const box = card.box;
      const hl = box ? [{ v: box[1], stroke: '#c92a2a', label: `±kc₂ = ${fmt(box[1])}` }, { v: -box[1], stroke: '#c92a2a', label: '' }] : [];
      const vl = box ? [{ t: box[0], stroke: '#c92a2a', label: `±kc₁ = ${fmt(box[0])}` }, { t: -box[0], stroke: '#c92a2a', label: '' }] : [];
      const xr = extent(lines.map((l) => l.xs), box ? [box[0], -box[0]] : []);
      const yr = extent(lines.map((l) => l.ys), box ? [box[1], -box[1]] : []);
      const hgt = this.xyHeight(w);
      card.svg = { xlabel: card.xlabel, ylabel: card.ylabel, xr, yr, lines, hlines: hl, vlines: vl, font: this.big ? 17 : 12 };
      card.body.innerHTML = xySvg(card.svg, w, hgt, `${card.title}: ${card.fig}`);
      this.markDrawn(card);
    }
  }

  /** New sizes are taken by each chart at its next redraw, two charts a frame. */
  resize() {
    if (!this.cards.length) return;
    let changed = false;
    for (const card of this.cards) {
      const w = card.el.querySelector('.card-body').clientWidth;
      for (const c of card.charts.filter((x) => x.u)) {
        const height = this.chartHeight(card, c);
        // A size asked for and not yet taken is dropped when the chart fits again.
        c.want = Math.abs(c.u.width - w) > 2 || c.u.height !== height ? { width: Math.max(300, w), height } : null;
        changed ||= !!c.want;
      }
    }
    if (changed) this.redrawAll();
  }

  // Measurement cursors.

  /** Click: cursor A; Shift+click: cursor B; each snaps to the nearest sample of the first run. */
  placeCursor(chart, ev) {
    if (ev.detail > 1) return; // a double click resets the zoom
    const t = chart.u.posToVal(ev.offsetX, 'x');
    const ts = this.runs[0]?.cols?.t || [];
    const snapped = ts.length ? ts[nearest(ts, t)] : t;
    this.cursors[ev.shiftKey ? 'b' : 'a'] = snapped;
    for (const c of this.allCharts()) c.u.redraw(false);
    this.updateReadouts();
  }

  clearCursors() {
    this.cursors = { a: null, b: null };
    for (const c of this.allCharts()) c.u.redraw(false);
    this.updateReadouts();
  }

  /** The value of series s at time t: the run's sample nearest to t. */
  valueAt(s, t) {
    if (s.src) return s.src.y[nearest(s.src.t, t)];
    const cols = this.runs[s.r]?.cols || {};
    return (cols[s.col] || [])[nearest(cols.t || [], t)];
  }

  /** Under each chart: t at A and B, Δt, and per visible series its values and Δy. */
  updateReadouts() {
    const { a, b } = this.cursors;
    for (const c of this.allCharts()) {
      if (a == null && b == null) { c.readout.replaceChildren(); continue; }
      const parts = [`A: t = ${a == null ? '—' : `${fmt(a, 5)} s`}`, `B: t = ${b == null ? '—' : `${fmt(b, 5)} s`}`];
      if (a != null && b != null) parts.push(`Δt = ${fmt(b - a, 5)} s`);
      const rows = c.series.filter((s, i) => c.u.series[i + 1].show).map((s) => {
        const ya = a == null ? null : this.valueAt(s, a);
        const yb = b == null ? null : this.valueAt(s, b);
        return element('li', null, element('span', { class: 'swatch', style: `background:${s.stroke}` }), `${s.label}: `, fmt(ya, 5), b != null ? [' → ', fmt(yb, 5)] : '',
          ya != null && yb != null ? element('strong', null, `, Δy = ${fmt(yb - ya, 5)}`) : '');
      });
      c.readout.replaceChildren(element('div', null, parts.join(' · '), ' ', button('small', { onclick: () => this.clearCursors() }, 'Clear cursors')), element('ul', { class: 'tight' }, rows));
    }
  }

  cursorMarks() {
    return Object.entries(this.cursors).filter(([, t]) => t != null).map(([k, t]) => ({ t, stroke: '#0b7285', width: 1.5, dash: [], label: `${k.toUpperCase()} ${fmt(t, 4)} s`, kind: 'cursor' }));
  }

  /** The previous run of the same plant under a single run (run.ghost, run.js), when shown. */
  ghost() { return this.showGhost && this.runs.length === 1 ? this.runs[0].ghost || null : null; }

  /** The ghost's series of a chart: those of the run's own columns it has (not y_d, the same reference). */
  ghostSeries(chart, g = this.ghost()) { return g ? chart.series.filter((s) => s.r === 0 && s.col && s.col !== 'yd' && g.cols[s.col]) : []; }

  /** The ghost's extremes on a chart, as bounds: its trace stays inside the y axis. */
  ghostExtent(chart) {
    const g = this.ghost();
    return this.ghostSeries(chart, g).flatMap((s) => g.ext[s.col].map((v) => ({ v })));
  }

  /**
   * The ghost as faint lines in the series' own colours, drawn before the grid and the run's
   * series (uPlot's drawClear): under the new run. chart.ghostDrawn counts the points drawn.
   */
  drawGhost(u, chart) {
    chart.ghostDrawn = 0;
    const g = this.ghost();
    const series = this.ghostSeries(chart, g);
    if (!series.length) return;
    const ctx = u.ctx;
    const { left, top, width, height } = u.bbox;
    ctx.save();
    ctx.beginPath();
    ctx.rect(left, top, width, height);
    ctx.clip();
    ctx.globalAlpha = 0.28;
    ctx.lineWidth = (this.big ? 3 : 2.2) * uPlot.pxRatio;
    ctx.lineJoin = 'round';
    ctx.setLineDash([]);
    for (const s of series) {
      const ys = g.cols[s.col];
      ctx.strokeStyle = s.stroke.slice(0, 7);
      ctx.beginPath();
      let pen = false;
      for (let i = 0; i < g.t.length; i++) {
        const v = ys[i];
        if (v == null) { pen = false; continue; }
        const x = u.valToPos(g.t[i], 'x', true);
        const y = u.valToPos(v, 'y', true);
        if (pen) ctx.lineTo(x, y); else { ctx.moveTo(x, y); pen = true; }
        chart.ghostDrawn++;
      }
      ctx.stroke();
    }
    ctx.restore();
  }

  /** Show or hide the ghost (remembered on this browser). */
  setGhost(on) {
    this.showGhost = on;
    localStorage.setItem('backstep.ghost', on ? '1' : '0');
    this.redrawNow();
  }

  /** Per chart made, for the tests: the ghost's id, the columns it shows and the points it drew last. */
  ghostStats() {
    const g = this.ghost();
    return this.cards.flatMap((card) => (card.charts || []).filter((c) => c.u).map((c) => ({ plot: card.id, ylabel: c.ylabel, id: g?.id ?? null, cols: this.ghostSeries(c, g).map((x) => x.col), drawn: c.ghostDrawn || 0 })));
  }

  drawMarks(u, chart) {
    const ctx = u.ctx;
    const { left, top, width, height } = u.bbox;
    const dpr = uPlot.pxRatio;
    const fontPx = Math.round((this.big ? 16 : 11) * dpr);
    const line = (m, x0, y0, x1, y1) => {
      ctx.strokeStyle = m.stroke;
      ctx.lineWidth = (m.width || 1.5) * (this.big ? 1.4 : 1) * dpr;
      ctx.setLineDash((m.dash || [7, 5]).map((d) => d * dpr));
      ctx.beginPath(); ctx.moveTo(x0, y0); ctx.lineTo(x1, y1); ctx.stroke();
    };
    // A label on a white box, left or right of x.
    const label = (m, x, y, right) => {
      if (!m.label) return;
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
    for (const m of [...chart.vmarks(), ...this.cursorMarks()]) {
      const x = u.valToPos(m.t, 'x', true);
      if (x < left - 1 || x > left + width + 1) continue;
      line(m, x, top, x, top + height);
      const right = x + ctx.measureText(m.label).width + 10 * dpr > left + width;
      label(m, right ? x - 5 * dpr : x + 5 * dpr, top + (6 + k++ * (fontPx / dpr + 6)) * dpr, right);
    }
    // Points: a ring and the value, e.g. where z₂ crossed its barrier.
    for (const p of chart.pmarks ? chart.pmarks() : []) {
      const x = u.valToPos(p.t, 'x', true);
      const y = u.valToPos(p.v, 'y', true);
      ctx.setLineDash([]);
      ctx.strokeStyle = p.stroke;
      ctx.lineWidth = 2.5 * dpr;
      ctx.beginPath(); ctx.arc(x, y, 6 * dpr, 0, 2 * Math.PI); ctx.stroke();
      const right = x + ctx.measureText(p.label).width + 14 * dpr > left + width;
      label(p, right ? x - 10 * dpr : x + 10 * dpr, y - fontPx - 4 * dpr, right);
    }
    ctx.restore();
  }

  /** Per chart and series, for the tests: `points` (finite samples in range), `drawn`, and their extremes. */
  stats() {
    const range = (a) => a.reduce(([lo, hi, n], v) => (v != null && Number.isFinite(v) ? [Math.min(lo, v), Math.max(hi, v), n + 1] : [lo, hi, n]), [Infinity, -Infinity, 0]);
    return this.cards.map((card) => ({
      plot: card.id,
      charts: card.charts.filter((c) => c.u).map((c) => {
        const raw = this.rawData(c);
        const [i0, i1] = this.zoom ? indexRange(raw[0], this.zoom[0], this.zoom[1]) : [0, raw[0].length];
        return c.u.series.slice(1).map((s, i) => {
          const [min, max, points] = range((raw[i + 1] || []).slice(i0, i1));
          const [dmin, dmax, drawn] = range(c.u.data[i + 1] || []);
          return { label: s.label, points, drawn, min, max, drawnMin: dmin, drawnMax: dmax, width: Math.round(c.u.bbox.width / uPlot.pxRatio) };
        });
      }),
    }));
  }

  /** Redraw everything `frames` times; answers ms per full redraw (cutting, decimating, drawing). */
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

  /** A card as SVG: each chart's visible range and series, its bounds and marks, a legend. */
  cardSvg(card) {
    const w = 900;
    const font = this.big ? 17 : 12;
    if (card.kind === 'xy') return { svg: cardSvg(`${card.title} — ${this.runs.map((r) => r.label).join('  vs  ')}`, [{ ...card.svg, font }], w, 640), w, h: 668 };
    const charts = card.charts.map((c) => {
      const u = c.u;
      const lines = u.series.slice(1).map((s, i) => ({ s, i })).filter(({ s }) => s.show)
        .map(({ s, i }) => ({ xs: u.data[0], ys: u.data[i + 1], stroke: c.series[i].stroke, width: s.width, dash: c.series[i].dash, label: s.label }));
      return { xlabel: 't (s)', ylabel: c.ylabel, xr: [u.scales.x.min, u.scales.x.max], yr: [u.scales.y.min, u.scales.y.max], lines, font,
        hlines: c.bounds(), vlines: [...c.vmarks(), ...this.cursorMarks()], points: (c.pmarks ? c.pmarks() : []).map((p) => ({ x: p.t, y: p.v, stroke: p.stroke, label: p.label })) };
    });
    const hh = 360;
    return { svg: cardSvg(`${card.title} — ${this.runs.map((r) => r.label).join('  vs  ')}`, charts, w, hh), w, h: 28 + charts.length * hh };
  }

  async save(card, kind) {
    const { svg, w, h: hh } = this.cardSvg(card);
    const name = `backstep-${card.id}-${this.runs.map((r) => String(r.id).slice(0, 8)).join('-')}`;
    if (kind === 'svg') download(`${name}.svg`, new Blob([svg], { type: 'image/svg+xml' }));
    else download(`${name}.png`, await svgToPng(svg, w, hh, 3));
  }
}
