// Lab exercises (`--presets DIR`, SPEC 6.6): presets with a title, a task text and fields a
// student may not change. They join the preset picker; the chosen one's task shows above
// the form, and its locked fields are disabled there (the server refuses changes to them).
import { element, $ } from './util.js';
import { api } from './api.js';
import { state } from './state.js';
import { goalText } from './lab.js';

export async function loadExercises() {
  let list = [];
  try { list = (await api.presets()).presets.filter((p) => p.exercise); } catch { return; }
  state.exercises = Object.fromEntries(list.map((p) => [p.name, p.exercise]));
  if (!list.length) return;
  $('#preset').append(element('optgroup', { label: 'Lab exercises' },
    list.map((p) => element('option', { value: p.name, title: p.exercise.title }, `${p.name} — ${p.exercise.title}`))));
  state.presets.push(...list.map((p) => ({ name: p.name, description: p.exercise.title })));
}

/** The task of the chosen preset above the form, and its locked fields disabled. */
export function applyExercise() {
  const ex = state.exercises?.[state.presetName];
  let box = $('#exercise');
  if (!box) $('#preset-desc').after(box = element('div', { id: 'exercise', class: 'exercise', role: 'note', style: 'border-left:3px solid #2563eb;padding-left:.7em;margin:.5em 0' }));
  box.hidden = !ex;
  if (ex) {
    box.replaceChildren(element('h3', null, ex.title), element('p', { class: 'task', style: 'white-space:pre-wrap' }, ex.task),
      ex.goal ? element('p', { class: 'goal', id: 'exercise-goal' }, element('strong', null, 'Goal: '), goalText(ex.goal)) : '',
      ex.locked.length ? element('p', { class: 'muted small' }, `Fixed by this exercise: ${ex.locked.join(', ')}`) : '');
  }
  lockFields();
}

/** `controller.kb.1` and `controller.kb[1]` are one path. */
const norm = (p) => p.replace(/\.(\d+)(?=\.|\[|$)/g, '[$1]');

/** Disables the form's inputs under a locked path of the chosen exercise. */
export function lockFields() {
  const locked = (state.exercises?.[state.presetName]?.locked || []).map(norm);
  if (!locked.length) return;
  for (const el of document.querySelectorAll('#form [data-path]')) {
    const p = norm(el.dataset.path);
    if (locked.some((l) => p === l || p.startsWith(`${l}.`) || p.startsWith(`${l}[`))) {
      el.disabled = true;
      el.title = 'Fixed by this exercise';
      el.classList.add('locked');
    }
  }
}
