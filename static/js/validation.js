// Validation while editing (POST /api/validate) and the problems and warnings shown beside
// the fields they name, with a summary above the Run button.
import { h, $, parentPath } from './util.js';
import { api } from './api.js';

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
    else if (e.status === 404) showProblems([], [], null, 'This server has no /api/validate; problems show when you press Run.');
    else showProblems([], [], null, `Validation failed: ${e.message}`);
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

export function showProblems(errors, warnings, message, note) {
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
  } else if (message) box.append(h('div', { class: 'errors' }, message));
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

export function showGeneral(msg) {
  $('#validation').prepend(h('div', { class: 'errors general' }, msg));
}
