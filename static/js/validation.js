// Validation while editing (POST /api/validate) and the problems and warnings shown beside
// the fields they name, with a summary above the Run button.
import { element, $, parentPath, getPath } from './util.js';
import { state } from './state.js';
import { api } from './api.js';
import { whenBack } from './net.js';

whenBack(() => validateSoon(0));

// The kinds a problem names (docs/wire.md, "Errors"), in words.
const KIND = { number: 'a number', integer: 'a whole number', 'unsigned integer': 'a whole number ≥ 0', boolean: 'true or false',
  string: 'text', array: 'a list [...]', object: 'an object {...}', null: 'null' };
const kindWords = (kind) => KIND[kind] || kind;
const list = (names) => names.join(', ');

/** A value the user wrote, as the problem shows it: `the text "abc"`, `1.5`, `a list`. */
function written(value, received) {
  if (typeof value === 'string') return `the text ${JSON.stringify(value)}`;
  if (typeof value === 'number' || typeof value === 'boolean' || value === null) return String(value);
  if (Array.isArray(value)) return 'a list';
  if (value && typeof value === 'object') return 'an object';
  return kindWords(received);
}

/**
 * A problem in plain words, from the kinds the server names (`expected`, `received`) and the
 * value at its path in the spec being edited; a problem without kinds keeps its reason.
 */
export function plainReason(problem, spec = state.spec) {
  const { expected, received, path = '' } = problem;
  const name = path.replace(/^.*\./, '').replace(/\[\d+\]$/, '');
  const value = spec ? getPath(spec, path) : undefined;
  if (received === 'unknown field') return `unknown field “${name}”${expected?.length ? `; the fields here are ${list(expected)}` : ''}`;
  if (received === 'unknown variant' && value !== undefined) return `“${value}” is not one of ${list(expected || [])}`;
  if (received === 'missing field') return `the field “${(expected || [name])[0]}” is required`;
  if (typeof expected === 'string' && received) return `must be ${kindWords(expected)}, not ${written(value, received)}`;
  return problem.reason || '';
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
  const errors = serverErrors.map((d) => ({ ...d, reason: plainReason(d) }));
  if (errors.length) for (const d of typeProblems()) if (!errors.some((x) => x.path === d.path)) errors.push(d);
  for (const el of document.querySelectorAll('#form .has-error, #form .has-warn, #form .invalid')) el.classList.remove('has-error', 'has-warn', 'invalid');
  for (const el of document.querySelectorAll('#form .field-error, #form .field-warn')) el.replaceChildren();
  const general = [];
  for (const d of errors) {
    const loc = locate(d.path || '');
    if (!loc?.field) { general.push(d); continue; }
    loc.field.classList.add('has-error');
    if (loc.input) loc.input.classList.add('invalid');
    loc.field.querySelector('.field-error').append(element('div', { class: 'problem', dataset: { path: d.path } }, element('code', null, d.path), ' ', d.reason));
    const sec = loc.field.closest('details');
    if (sec) sec.open = true;
  }
  for (const w of warnings) {
    const loc = w.path && locate(w.path);
    if (loc?.field) {
      loc.field.classList.add('has-warn');
      loc.field.querySelector('.field-warn').append(element('div', { class: 'problem' }, '⚠ ', w.message));
    }
  }
  const box = $('#validation');
  const count = (a, what) => `${a.length} ${what}${a.length > 1 ? 's' : ''}`;
  box.replaceChildren();
  if (errors.length) {
    box.append(element('div', { class: 'errors' },
      element('strong', null, `✖ ${count(errors, 'problem')} — the run cannot start`),
      element('ul', null, errors.map((d) => element('li', null, element('a', { href: '#', onclick: (ev) => { ev.preventDefault(); focusPath(d.path); } }, element('code', null, d.path || '(spec)')), ' ', d.reason)))));
  } else if (message) box.append(element('div', { class: 'errors' }, message));
  if (warnings.length) {
    box.append(element('div', { class: 'warnings' }, element('strong', null, `⚠ ${count(warnings, 'warning')} (the run can start)`),
      element('ul', null, warnings.map((w) => element('li', null, w.path ? element('code', null, w.path) : null, ' ', w.message)))));
  }
  if (!errors.length && !warnings.length && !message) box.append(element('div', { class: 'ok' }, note || '✔ Spec is valid'));
  $('#run').disabled = false;
  if (general.length) box.prepend(element('div', { class: 'errors general' }, general.map((d) => element('div', null, element('code', null, d.path || '(spec)'), ' ', d.reason))));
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
  const el = element('div', { class: `errors general${net ? ' net-error' : ''}`, role: 'alert' }, msg);
  $('#validation').prepend(el);
  return el;
}
