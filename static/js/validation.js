// Validation while editing (POST /api/validate) and the problems and warnings shown beside
// the fields they name, with a summary above the Run button.
import { h, $, parentPath } from './util.js';
import { api } from './api.js';
import { whenBack } from './net.js';

whenBack(() => validateSoon(0));

const KIND = { f64: 'a number', f32: 'a number', u64: 'a whole number ≥ 0', u32: 'a whole number ≥ 0', usize: 'a whole number ≥ 0', u8: 'a whole number ≥ 0',
  i64: 'a whole number', i32: 'a whole number', bool: 'true or false', 'a string': 'text', 'a sequence': 'a list [...]', 'a map': 'an object {...}', 'a boolean': 'true or false' };
const kind = (k) => KIND[k.trim()] || KIND[k.replace(/^struct \w+$/, 'a map')] || k.replace(/`/g, '');
const what = (v) => v.replace(/^string (.*)$/, 'the text $1').replace(/^(?:integer|floating point|boolean) `(.*)`$/, '$1').replace(/^sequence$/, 'a list').replace(/^map$/, 'an object');

/** The deserialiser's wording ("invalid type: string "abc", expected f64") in plain words. */
export function plainReason(r) {
  let m = r.match(/^invalid type: (.+?), expected (.+)$/);
  if (m) return `must be ${kind(m[2])}, not ${what(m[1])}`;
  m = r.match(/^invalid value: (.+?), expected (.+)$/);
  if (m) return `must be ${kind(m[2])} (got ${what(m[1])})`;
  m = r.match(/^unknown (field|variant) `(.+?)`, expected (?:one of )?(.+)$/);
  if (m) return m[1] === 'field' ? `unknown field “${m[2]}”; the fields here are ${m[3].replace(/`/g, '')}` : `“${m[2]}” is not one of ${m[3].replace(/`/g, '')}`;
  m = r.match(/^missing field `(.+?)`$/);
  if (m) return `the field “${m[1]}” is required`;
  return r;
}

/**
 * Every form number that is not one. The server stops at the first type error in a spec, so
 * the page lists the others itself, with the same paths.
 */
function typeProblems() {
  const out = [];
  for (const el of document.querySelectorAll('#form input.in-num, #form input.in-int')) {
    const v = el.value.trim();
    if (!v || /^-?[\d.]+(?:e-?\d+)?\s*\/\s*[\d.]+(?:e-?\d+)?$/i.test(v)) continue;
    const int = el.classList.contains('in-int');
    const n = Number(v);
    if (!Number.isFinite(n)) out.push({ path: el.dataset.path, reason: `must be ${int ? 'a whole number' : 'a number'}, not the text "${v}"` });
    else if (int && !Number.isInteger(n)) out.push({ path: el.dataset.path, reason: `must be a whole number, not ${v}` });
  }
  return out;
}

let seq = 0;
let timer = 0;
let body = () => ({});

/** Where the request body comes from (the editor's requestBody). */
export function validateFrom(getBody) { body = getBody; }
export function cancelValidation() { clearTimeout(timer); }

export function validateSoon(delay = 350) {
  clearTimeout(timer);
  timer = setTimeout(validate, delay);
}

async function validate() {
  const mine = ++seq;
  try {
    const res = await api.validate(body());
    if (mine === seq) showProblems([], res?.warnings || []);
  } catch (e) {
    if (mine !== seq) return;
    if (e.status === 422) showProblems(e.details, [], e.body?.error?.message);
    else if (e.status === 401) showProblems([], [], null, 'The spec is checked once you are signed in.');
    else if (e.status === 404) showProblems([], [], null, 'This server has no /api/validate; problems show when you press Run.');
    else if (e.net) { showProblems([], []); showGeneral('Could not check the spec: the server is not answering. It is checked again once the server is back.', true); }
    else { showProblems([], []); showGeneral(`Could not check the spec: ${e.message}`); }
  }
}

/** Find the form element for a path, walking up to a parent field when needed. */
function locate(path) {
  let p = path.replace(/^(overrides|spec)\./, '');
  while (p) {
    const input = document.querySelector(`#form [data-path="${CSS.escape(p)}"]`);
    if (input) return { field: input.closest('.field, .subhead'), input };
    const field = document.querySelector(`#form [data-field="${CSS.escape(p)}"]`);
    if (field) return { field, input: null };
    p = parentPath(p);
  }
  return null;
}

export function showProblems(serverErrors, warnings, message, note) {
  // Plain words, and every type error of the form (the server names only the first).
  const errors = serverErrors.map((d) => ({ ...d, reason: plainReason(d.reason || '') }));
  if (errors.length) for (const d of typeProblems()) if (!errors.some((x) => x.path === d.path)) errors.push(d);
  for (const el of document.querySelectorAll('#form .has-error, #form .has-warn, #form .invalid')) el.classList.remove('has-error', 'has-warn', 'invalid');
  for (const el of document.querySelectorAll('#form .field-error, #form .field-warn')) el.replaceChildren();
  const general = [];
  for (const d of errors) {
    const loc = locate(d.path || '');
    if (!loc?.field) { general.push(d); continue; }
    loc.field.classList.add('has-error');
    if (loc.input) loc.input.classList.add('invalid');
    loc.field.querySelector('.field-error').append(h('div', { class: 'problem', dataset: { path: d.path } }, h('code', null, d.path), ' ', d.reason));
    const sec = loc.field.closest('details');
    if (sec) sec.open = true;
  }
  for (const w of warnings) {
    const loc = w.path && locate(w.path);
    if (loc?.field) {
      loc.field.classList.add('has-warn');
      loc.field.querySelector('.field-warn').append(h('div', { class: 'problem' }, '⚠ ', w.message));
    }
  }
  const box = $('#validation');
  const count = (a, what) => `${a.length} ${what}${a.length > 1 ? 's' : ''}`;
  box.replaceChildren();
  if (errors.length) {
    box.append(h('div', { class: 'errors' },
      h('strong', null, `✖ ${count(errors, 'problem')} — the run cannot start`),
      h('ul', null, errors.map((d) => h('li', null, h('a', { href: '#', onclick: (ev) => { ev.preventDefault(); focusPath(d.path); } }, h('code', null, d.path || '(spec)')), ' ', d.reason)))));
  } else if (message) box.append(h('div', { class: 'errors' }, plainReason(message.replace(/^the spec is invalid: [^:]+: /, ''))));
  if (warnings.length) {
    box.append(h('div', { class: 'warnings' }, h('strong', null, `⚠ ${count(warnings, 'warning')} (the run can start)`),
      h('ul', null, warnings.map((w) => h('li', null, w.path ? h('code', null, w.path) : null, ' ', w.message)))));
  }
  if (!errors.length && !warnings.length && !message) box.append(h('div', { class: 'ok' }, note || '✔ Spec is valid'));
  $('#run').disabled = false;
  if (general.length) box.prepend(h('div', { class: 'errors general' }, general.map((d) => h('div', null, h('code', null, d.path || '(spec)'), ' ', d.reason))));
}

export function focusPath(path) {
  const loc = locate(path || '');
  if (!loc) return;
  (loc.input || loc.field).scrollIntoView({ block: 'center', behavior: 'smooth' });
  loc.input?.focus();
}

/** A message above Run; `net`: it only says the server was away, and goes once it is back. */
export function showGeneral(msg, net = false) {
  for (const el of document.querySelectorAll('#validation .net-error')) el.remove();
  const el = h('div', { class: `errors general${net ? ' net-error' : ''}`, role: 'alert' }, msg);
  $('#validation').prepend(el);
  return el;
}
