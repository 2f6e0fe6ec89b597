// Plots as SVG: the XY cards (phase plane, hysteresis loop) are drawn with it, and every
// chart is exported with it (SVG as it is, PNG rasterised at three times the screen size).
import { fmt } from './util.js';

const esc = (s) => String(s).replace(/&/g, '&amp;').replace(/</g, '&lt;').replace(/>/g, '&gt;').replace(/"/g, '&quot;');

/** About `count` round tick values covering [lo, hi]. */
export function niceTicks(lo, hi, count = 6) {
  if (!(hi > lo)) return [lo];
  const raw = (hi - lo) / count;
  const mag = 10 ** Math.floor(Math.log10(raw));
  const step = [1, 2, 2.5, 5, 10].map((m) => m * mag).find((s) => s >= raw) || 10 * mag;
  const out = [];
  for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) out.push(Math.abs(v) < step * 1e-9 ? 0 : v);
  return out;
}

/**
 * One chart as an SVG group of size w x h at (x0, y0): axes with ticks, lines (xs, ys),
 * horizontal bounds, vertical marks, points and a legend under it.
 * p = {title, xlabel, ylabel, xr, yr, lines: [{xs, ys, stroke, width, dash, label}],
 * hlines: [{v, stroke, label}], vlines: [{t, stroke, label}], points: [{x, y, stroke, label}], font}
 */
export function chartSvg(p, x0, y0, w, h) {
  const f = p.font || 12;
  const L = 6.5 * f;
  const B = 3.4 * f;
  const legendRows = Math.ceil((p.lines || []).length / 3);
  const T = p.title ? 1.8 * f : 0.8 * f;
  const pw = w - L - f;
  const ph = h - T - B - legendRows * 1.5 * f;
  const [xa, xb] = p.xr;
  const [ya, yb] = p.yr;
  const X = (v) => L + ((v - xa) / (xb - xa || 1)) * pw;
  const Y = (v) => T + ph - ((v - ya) / (yb - ya || 1)) * ph;
  const o = [`<g transform="translate(${x0},${y0})" font-family="system-ui, sans-serif" font-size="${f}">`];
  if (p.title) o.push(`<text x="${L}" y="${1.2 * f}" font-weight="600" font-size="${1.15 * f}">${esc(p.title)}</text>`);
  o.push(`<defs><clipPath id="c${x0}_${y0}"><rect x="${L}" y="${T}" width="${pw}" height="${ph}"/></clipPath></defs>`);
  for (const v of niceTicks(xa, xb)) o.push(`<line x1="${X(v)}" x2="${X(v)}" y1="${T}" y2="${T + ph}" stroke="#e9ecef"/><text x="${X(v)}" y="${T + ph + 1.3 * f}" text-anchor="middle">${fmt(v, 3)}</text>`);
  for (const v of niceTicks(ya, yb, 5)) o.push(`<line x1="${L}" x2="${L + pw}" y1="${Y(v)}" y2="${Y(v)}" stroke="#e9ecef"/><text x="${L - 0.4 * f}" y="${Y(v) + 0.35 * f}" text-anchor="end">${fmt(v, 3)}</text>`);
  o.push(`<rect x="${L}" y="${T}" width="${pw}" height="${ph}" fill="none" stroke="#343a40"/>`);
  o.push(`<text x="${L + pw / 2}" y="${T + ph + 2.8 * f}" text-anchor="middle" font-weight="600">${esc(p.xlabel)}</text>`);
  o.push(`<text transform="translate(${1.1 * f},${T + ph / 2}) rotate(-90)" text-anchor="middle" font-weight="600">${esc(p.ylabel)}</text>`);
  o.push(`<g clip-path="url(#c${x0}_${y0})" fill="none">`);
  const dash = (d) => (d && d.length ? ` stroke-dasharray="${d.join(' ')}"` : '');
  for (const l of p.lines || []) {
    let d = '';
    let pen = 'M';
    for (let i = 0; i < l.xs.length; i++) {
      const x = l.xs[i];
      const y = l.ys[i];
      if (x == null || y == null || !Number.isFinite(x) || !Number.isFinite(y)) { pen = 'M'; continue; }
      d += `${pen}${X(x).toFixed(2)},${Y(y).toFixed(2)}`;
      pen = 'L';
    }
    o.push(`<path d="${d}" stroke="${l.stroke}" stroke-width="${l.width || 1.5}"${dash(l.dash)}/>`);
  }
  for (const b of p.hlines || []) o.push(`<line x1="${L}" x2="${L + pw}" y1="${Y(b.v)}" y2="${Y(b.v)}" stroke="${b.stroke}" stroke-width="1.5"${dash(b.dash || [7, 5])}/><text x="${L + pw - 4}" y="${Y(b.v) + (b.v >= 0 ? 1.1 * f : -0.4 * f)}" text-anchor="end" fill="${b.stroke}" stroke="none">${esc(b.label)}</text>`);
  for (const m of p.vlines || []) o.push(`<line x1="${X(m.t)}" x2="${X(m.t)}" y1="${T}" y2="${T + ph}" stroke="${m.stroke}" stroke-width="${m.width || 1.5}"${dash(m.dash || [7, 5])}/><text x="${X(m.t) + 4}" y="${T + 1.1 * f}" fill="${m.stroke}" stroke="none">${esc(m.label)}</text>`);
  for (const q of p.points || []) o.push(`<circle cx="${X(q.x)}" cy="${Y(q.y)}" r="${0.4 * f}" fill="${q.stroke}"/><text x="${X(q.x) + 0.6 * f}" y="${Y(q.y) - 0.5 * f}" fill="${q.stroke}" stroke="none">${esc(q.label || '')}</text>`);
  o.push('</g>');
  (p.lines || []).forEach((l, k) => {
    const lx = L + (k % 3) * (pw / 3);
    const ly = T + ph + B + Math.floor(k / 3) * 1.5 * f;
    o.push(`<line x1="${lx}" x2="${lx + 1.8 * f}" y1="${ly - 0.35 * f}" y2="${ly - 0.35 * f}" stroke="${l.stroke}" stroke-width="3"${dash(l.dash)}/><text x="${lx + 2.3 * f}" y="${ly}">${esc(l.label)}</text>`);
  });
  o.push('</g>');
  return o.join('');
}

/** A whole SVG document of charts stacked vertically, each w x h. */
export function cardSvg(title, charts, w, h) {
  const top = title ? 28 : 0;
  const body = charts.map((c, i) => chartSvg(c, 0, top + i * h, w, h)).join('');
  return `<svg xmlns="http://www.w3.org/2000/svg" width="${w}" height="${top + charts.length * h}" viewBox="0 0 ${w} ${top + charts.length * h}">`
    + `<rect width="100%" height="100%" fill="#fff"/>${title ? `<text x="8" y="20" font-family="system-ui, sans-serif" font-size="16" font-weight="600">${esc(title)}</text>` : ''}${body}</svg>`;
}

/** An XY chart (signal against signal) as an inline SVG with a text alternative. */
export function xySvg(p, w, h, alt) {
  const svg = cardSvg('', [p], w, h);
  return svg.replace('<svg ', `<svg role="img" aria-label="${esc(alt)}" `);
}

/** Range of some arrays with a margin, ignoring null and non-finite values. */
export function extent(arrays, extra = []) {
  let lo = Infinity;
  let hi = -Infinity;
  for (const a of arrays) for (const v of a) if (v != null && Number.isFinite(v)) { if (v < lo) lo = v; if (v > hi) hi = v; }
  for (const v of extra) { if (v < lo) lo = v; if (v > hi) hi = v; }
  if (!(hi >= lo)) return [-1, 1];
  const pad = (hi - lo) * 0.06 || Math.abs(hi) * 0.1 || 1;
  return [lo - pad, hi + pad];
}

/** The SVG text rasterised at `scale` times its size, as a PNG blob. */
export function svgToPng(svg, w, h, scale = 3) {
  return new Promise((resolve, reject) => {
    const url = URL.createObjectURL(new Blob([svg], { type: 'image/svg+xml' }));
    const img = new Image();
    img.onload = () => {
      const cv = document.createElement('canvas');
      cv.width = Math.round(w * scale);
      cv.height = Math.round(h * scale);
      const ctx = cv.getContext('2d');
      ctx.scale(scale, scale);
      ctx.drawImage(img, 0, 0, w, h);
      URL.revokeObjectURL(url);
      cv.toBlob((b) => (b ? resolve(b) : reject(new Error('no PNG'))), 'image/png');
    };
    img.onerror = () => { URL.revokeObjectURL(url); reject(new Error('the SVG did not load')); };
    img.src = url;
  });
}
