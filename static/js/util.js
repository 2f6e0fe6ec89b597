// Small helpers shared by the dashboard modules: DOM building, formatting, paths, JSON.

/** Create an element: element('div', {class: 'x', onclick: fn}, child, 'text', ...) */
export function element(tag, attrs, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs || {})) {
    if (v == null || v === false) continue;
    if (k.startsWith('on') && typeof v === 'function') el.addEventListener(k.slice(2), v);
    else if (k === 'class') el.className = v;
    else if (k === 'dataset') Object.assign(el.dataset, v);
    else if (k in el && typeof v !== 'string') el[k] = v;
    else el.setAttribute(k, v === true ? '' : v);
  }
  for (const c of children.flat(Infinity)) if (c != null && c !== false) el.append(c instanceof Node ? c : String(c));
  return el;
}

export const button = (cls, attrs, ...children) => element('button', { type: 'button', class: cls, ...attrs }, ...children);
export const $ = (sel) => document.querySelector(sel);

/** A status or reason for people: "barrier_crossed" → "barrier crossed". */
export const words = (s) => String(s).replace(/_/g, ' ');
export const badge = (status) => element('span', { class: `badge st-${status}` }, words(status));

/** Number formatting with a few significant digits; exact value stays available elsewhere. */
export function fmt(v, digits = 4) {
  if (v == null) return '—';
  if (typeof v === 'boolean') return v ? 'yes' : 'no';
  if (typeof v !== 'number' || !Number.isFinite(v)) return String(v);
  const a = Math.abs(v);
  if (v && (a >= 1e6 || a < 1e-4)) return v.toExponential(digits - 1);
  return String(Number.isInteger(v) ? v : Number(v.toPrecision(digits)));
}

/** Parse 'controller.networks[0].grid.lo' into ['controller','networks',0,'grid','lo']. */
export function parsePath(p) {
  const out = [];
  for (const part of p.split('.')) {
    const m = part.match(/^([^[\]]*)((?:\[\d+\])*)$/);
    if (!m) { out.push(part); continue; }
    if (m[1]) out.push(m[1]);
    for (const idx of m[2].matchAll(/\[(\d+)\]/g)) out.push(Number(idx[1]));
  }
  return out;
}

export const getPath = (obj, p) => parsePath(p).reduce((o, t) => (o == null ? undefined : o[t]), obj);

export function setPath(obj, p, value) {
  const toks = parsePath(p);
  let o = obj;
  for (let i = 0; i < toks.length - 1; i++) {
    const t = toks[i];
    if (o[t] == null || typeof o[t] !== 'object') o[t] = typeof toks[i + 1] === 'number' ? [] : {};
    o = o[t];
  }
  o[toks[toks.length - 1]] = value;
}

/** Shorter path, for walking up from a detail path to a field that exists on the page. */
export function parentPath(p) {
  const q = p.replace(/(\.[^.[\]]*|\[\d+\])$/, '');
  return q === p ? null : q;
}

export const clone = (v) => (v === undefined ? undefined : JSON.parse(JSON.stringify(v)));
export const isObj = (v) => v != null && typeof v === 'object' && !Array.isArray(v);

/** RFC 7386 merge patch that turns `from` into `to` (arrays are replaced whole). */
export function mergePatch(from, to) {
  if (!isObj(from) || !isObj(to)) return JSON.stringify(from) === JSON.stringify(to) ? undefined : clone(to);
  const patch = {};
  for (const k of Object.keys(from)) if (!(k in to)) patch[k] = null;
  for (const [k, v] of Object.entries(to)) {
    const d = k in from ? mergePatch(from[k], v) : clone(v);
    if (d !== undefined) patch[k] = d;
  }
  return Object.keys(patch).length ? patch : undefined;
}

/** RFC 7386: `target` with the merge patch applied (a new object). */
export function applyPatch(target, patch) {
  if (!isObj(patch)) return clone(patch);
  const out = isObj(target) ? clone(target) : {};
  for (const [k, v] of Object.entries(patch)) if (v === null) delete out[k]; else out[k] = applyPatch(out[k], v);
  return out;
}

/** True when a merge patch can't express the change (a value set to null would delete it). */
export const patchHasNull = (p) => p === null || (isObj(p) && Object.values(p).some(patchHasNull));

export function download(filename, blob) {
  const url = URL.createObjectURL(blob);
  const a = element('a', { href: url, download: filename, style: 'display:none' });
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 5000);
}

export const downloadJSON = (filename, v, indent) => download(filename, new Blob([JSON.stringify(v, null, indent)], { type: 'application/json' }));

export const shortId = (id) => String(id || '').slice(0, 8);

export function timeAgo(iso) {
  const d = new Date(iso);
  return !iso || Number.isNaN(d.getTime()) ? iso || '' : d.toLocaleString(undefined, { month: 'short', day: 'numeric', hour: '2-digit', minute: '2-digit', second: '2-digit' });
}

export const sub = (i) => String(i).replace(/\d/g, (c) => '₀₁₂₃₄₅₆₇₈₉'[c]);
