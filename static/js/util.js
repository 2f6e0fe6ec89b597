// Small helpers shared by the dashboard modules: DOM building, formatting, paths, JSON.

/** Create an element: h('div', {class: 'x', onclick: fn}, child, 'text', ...) */
export function h(tag, attrs, ...children) {
  const el = document.createElement(tag);
  if (attrs) {
    for (const [k, v] of Object.entries(attrs)) {
      if (v == null || v === false) continue;
      if (k.startsWith('on') && typeof v === 'function') el.addEventListener(k.slice(2), v);
      else if (k === 'class') el.className = v;
      else if (k === 'dataset') Object.assign(el.dataset, v);
      else if (k === 'html') el.innerHTML = v;
      else if (k in el && typeof v !== 'string') el[k] = v;
      else el.setAttribute(k, v === true ? '' : v);
    }
  }
  for (const c of children.flat(Infinity)) {
    if (c == null || c === false) continue;
    el.append(c instanceof Node ? c : document.createTextNode(String(c)));
  }
  return el;
}

export const $ = (sel, root = document) => root.querySelector(sel);
export const $$ = (sel, root = document) => [...root.querySelectorAll(sel)];

/** Number formatting with a few significant digits; exact value stays available elsewhere. */
export function fmt(v, digits = 4) {
  if (v == null) return '—';
  if (typeof v === 'boolean') return v ? 'yes' : 'no';
  if (typeof v !== 'number') return String(v);
  if (!Number.isFinite(v)) return String(v);
  if (v === 0) return '0';
  const a = Math.abs(v);
  if (a >= 1e6 || a < 1e-4) return v.toExponential(digits - 1);
  if (Number.isInteger(v) && a < 1e6) return String(v);
  return String(Number(v.toPrecision(digits)));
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

export function joinPath(tokens) {
  let s = '';
  for (const t of tokens) s += typeof t === 'number' ? `[${t}]` : (s ? '.' : '') + t;
  return s;
}

export function getPath(obj, p) {
  let o = obj;
  for (const t of Array.isArray(p) ? p : parsePath(p)) {
    if (o == null) return undefined;
    o = o[t];
  }
  return o;
}

export function setPath(obj, p, value) {
  const toks = Array.isArray(p) ? p : parsePath(p);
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
  const toks = parsePath(p);
  if (toks.length <= 1) return null;
  return joinPath(toks.slice(0, -1));
}

export const clone = (v) => (v === undefined ? undefined : JSON.parse(JSON.stringify(v)));

export function deepEqual(a, b) {
  return JSON.stringify(a) === JSON.stringify(b);
}

/** RFC 7386 merge patch that turns `from` into `to` (arrays are replaced whole). */
export function mergePatch(from, to) {
  if (!isObj(from) || !isObj(to)) return deepEqual(from, to) ? undefined : clone(to);
  const patch = {};
  let any = false;
  for (const k of Object.keys(from)) {
    if (!(k in to)) { patch[k] = null; any = true; }
  }
  for (const [k, v] of Object.entries(to)) {
    if (!(k in from)) { patch[k] = clone(v); any = true; continue; }
    const d = mergePatch(from[k], v);
    if (d !== undefined) { patch[k] = d; any = true; }
  }
  return any ? patch : undefined;
}

/** True when a merge patch can't express the change (a value set to null would delete it). */
export function patchHasNull(p) {
  if (p === null) return true;
  if (!isObj(p)) return false;
  return Object.values(p).some((v) => v === null || (isObj(v) && patchHasNull(v)));
}

export const isObj = (v) => v != null && typeof v === 'object' && !Array.isArray(v);

export function download(filename, blobOrUrl) {
  const url = typeof blobOrUrl === 'string' ? blobOrUrl : URL.createObjectURL(blobOrUrl);
  const a = h('a', { href: url, download: filename, style: 'display:none' });
  document.body.append(a);
  a.click();
  a.remove();
  if (typeof blobOrUrl !== 'string') setTimeout(() => URL.revokeObjectURL(url), 5000);
}

export const shortId = (id) => (id ? String(id).slice(0, 8) : '');

export function timeAgo(iso) {
  if (!iso) return '';
  const d = new Date(iso);
  if (Number.isNaN(d.getTime())) return iso;
  return d.toLocaleString(undefined, { month: 'short', day: 'numeric', hour: '2-digit', minute: '2-digit', second: '2-digit' });
}

export const sub = (i) => String(i).split('').map((c) => '₀₁₂₃₄₅₆₇₈₉'[+c] ?? c).join('');
