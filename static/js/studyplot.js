// The study views' charts (SPEC 6.5), drawn with uPlot as the run views are: four or more
// labelled ticks an axis (log axes labelled as such), units, a cursor with a live legend,
// as wide as their box and larger in projector mode.
import { element, fmt } from './util.js';
import { board } from './state.js';

/** Five ticks spread evenly over [min, max] of a log axis (uPlot's own are decades only). */
export function logTicks(u, axis, min, max) {
  if (!(min > 0) || !(max > min)) return [min, max].filter((v) => v > 0);
  const [a, b] = [Math.log10(min), Math.log10(max)];
  return Array.from({ length: 5 }, (_, i) => 10 ** (a + ((b - a) * i) / 4));
}

/**
 * Four to nine ticks at round steps over [min, max] of a linear axis (uPlot's own, spaced by
 * pixels, give three on a low chart); whole numbers only when `whole`.
 */
export function linTicks(u, axis, min, max, whole = false) {
  if (!(max > min)) return [min];
  const raw = (max - min) / 8;
  const mag = 10 ** Math.floor(Math.log10(raw));
  let step = [1, 2, 2.5, 5, 10].map((m) => m * mag).find((x) => x >= raw);
  if (whole) step = Math.max(1, Math.round(step));
  const out = [];
  for (let v = Math.ceil(min / step) * step; v <= max + step * 1e-9; v += step) out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  return out;
}

/** A log scale's range: the data's, padded by a twentieth of its decades on each side. */
function logRange(u, min, max) {
  if (!(min > 0)) return [1, 10];
  if (!(max > min)) return [min / 1.5, min * 1.5];
  const pad = (Math.log10(max) - Math.log10(min)) / 20;
  return [min / 10 ** pad, max * 10 ** pad];
}

/** A linear scale's range: the data's, padded by 8 %. */
function linRange(u, min, max) {
  if (min == null || max == null) return [0, 1];
  if (max - min < 1e-12 * Math.max(1, Math.abs(max))) { const a = Math.abs(max) || 1; return [min - 0.1 * a, max + 0.1 * a]; }
  const pad = (max - min) * 0.08;
  return [min - pad, max + pad];
}

/** An axis' ticks: ours, every one labelled (uPlot's log axes label only some). */
const ticksOf = (log, whole) => ({ splits: log ? logTicks : (u, axis, min, max) => linTicks(u, axis, min, max, whole), filter: (u, splits) => splits });

/** An axis label, "(log scale)" added for a log axis. */
export const axisLabel = (text, log) => (log ? `${text} (log scale)` : text);

/** A study chart's size for a box `width` wide: wider in projector mode, never under 260 px. */
function chartSize(width, big) {
  const w = Math.max(260, Math.min(big ? 1100 : 720, width));
  return { width: w, height: big ? 360 : Math.round(Math.min(280, Math.max(200, w * 0.6))) };
}

/**
 * Keeps a chart as wide as its card's body: on a resize of it (the window, a phone turned,
 * projector mode), debounced, the chart takes the body's width (`size(width)` gives
 * {width, height}). The card says the chart's width in `data-width` once it has it.
 */
export function followWidth(card, u, size) {
  const body = card.querySelector('.card-body');
  let timer = 0;
  let shown = false; // once on the page, a card taken off it is done with
  const observer = new ResizeObserver(() => { clearTimeout(timer); timer = setTimeout(fit, 120); });
  function fit() {
    if (!card.isConnected) { if (shown) observer.disconnect(); return; }
    shown = true;
    const room = body.clientWidth;
    if (!room) return;
    const want = size(room);
    if (Math.abs(want.width - u.width) > 1 || want.height !== u.height) u.setSize(want);
    card.dataset.width = String(Math.round(u.width));
  }
  observer.observe(body);
  card.dataset.width = String(Math.round(u.width));
}

/**
 * A card with one uPlot chart: `x` sorted, `series` [{label, ys, stroke, width, dash,
 * points: 'filled' | 'hollow' | false, line}], `bands` [[upper, lower, fill]] (series from
 * 1). The card carries the chart as `.uplot`; `onClick(u, ev)` on a click. A heat map gives
 * fixed `xrange` and `yrange`, paints its cells in `draw(u)` and names the cell under the
 * cursor in `onCursor(u)`, without a legend (`legend: false`).
 */
export function studyChart({ id, title, note, xlabel, ylabel, xlog = false, ylog = false, xwhole = false, x, series, bands = [], onClick, width, xrange, yrange, draw, onCursor, legend = true }) {
  const big = board.big;
  const body = element('div', { class: 'card-body' });
  const card = element('section', { class: 'card plot-card study-chart', id, dataset: { plot: id } },
    element('header', { class: 'card-head' }, element('h3', null, title), note ? element('span', { class: 'fig' }, note) : null), body);
  const font = `${big ? 17 : 12}px system-ui, sans-serif`;
  const labelFont = `600 ${big ? 18 : 13}px system-ui, sans-serif`;
  const axis = { stroke: '#343a40', font, labelFont, grid: { stroke: '#e9ecef', width: 1 }, ticks: { stroke: '#ced4da', width: 1 } };
  const values = (u, vs) => vs.map((v) => (v == null ? '' : fmt(v, 3)));
  const fixed = (r) => (r ? () => r : null);
  const opts = {
    ...chartSize(width, big),
    cursor: { points: { size: big ? 9 : 6 }, drag: { x: false, y: false } },
    legend: { show: legend, live: true },
    scales: {
      x: { time: false, distr: xlog ? 3 : 1, log: 10, range: fixed(xrange) || (xlog ? logRange : linRange) },
      y: { distr: ylog ? 3 : 1, log: 10, range: fixed(yrange) || (ylog ? logRange : linRange) },
    },
    axes: [
      { ...axis, label: axisLabel(xlabel, xlog), size: big ? 60 : 46, values, ...ticksOf(xlog, xwhole) },
      { ...axis, label: axisLabel(ylabel, ylog), size: big ? 96 : 74, values, ...ticksOf(ylog, false) },
    ],
    bands: bands.map(([a, b, fill]) => ({ series: [a, b], fill })),
    series: [
      { label: xlabel, value: (u, v) => (v == null ? '—' : fmt(v, 5)) },
      ...series.map((s) => ({
        label: s.label, stroke: s.stroke, width: (s.width ?? 2) * (big ? 1.4 : 1), dash: s.dash, spanGaps: true,
        paths: s.line === false ? () => null : undefined,
        points: s.points ? { show: true, size: (s.points === 'filled' ? 9 : 8) * (big ? 1.3 : 1), width: 1.5, fill: s.points === 'filled' ? s.stroke : '#fff', stroke: s.stroke } : { show: false },
        value: (u, v) => (v == null ? '—' : fmt(v, 5)),
      })),
    ],
    hooks: { drawClear: draw ? [draw] : [], setCursor: onCursor ? [onCursor] : [] },
  };
  const u = new window.uPlot(opts, [x, ...series.map((s) => s.ys)], body);
  card.uplot = u;
  if (onClick) u.over.addEventListener('click', (ev) => onClick(u, ev));
  followWidth(card, u, (w) => chartSize(w, big));
  return card;
}

/** The width a study chart gets: that of the summary box it is shown in. */
export const studyWidth = () => (document.getElementById('summary')?.clientWidth || 480) - 40;
