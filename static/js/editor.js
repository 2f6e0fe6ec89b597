// The job being edited: presets, the form, the raw JSON view in sync with it, the request
// that Run sends (a preset and a merge patch where that expresses the edit), and Run itself.
import { element, $, clone, mergePatch, patchHasNull, isObj } from './util.js';
import { api, constants } from './api.js';
import { renderForm, structureKey } from './form.js';
import { state } from './state.js';
import { applyExercise, lockFields } from './exercise.js';
import { jobHash } from './routing.js';
import { schedulePreview } from './preview.js';
import { validateSoon, cancelValidation, showProblems, focusPath, showGeneral } from './validation.js';

export function loadPresets() {
  state.presets = constants.presets;
  $('#preset').replaceChildren(element('option', { value: '' }, '— custom (no preset) —'),
    ...state.presets.map((p) => element('option', { value: p.name, title: p.description }, p.description ? `${p.name} — ${p.description}` : p.name)));
}

export async function choosePreset(name, { keepSpec = false } = {}) {
  state.presetName = name || null;
  $('#preset').value = name || '';
  if (!name) { state.presetSpec = null; applyExercise(); if (!keepSpec) setSpec(state.spec || {}); return; }
  try {
    state.presetSpec = (await api.preset(name)).spec;
  } catch (e) {
    showGeneral(`Could not load preset ${name}: ${e.message}`);
    return;
  }
  $('#preset-desc').textContent = state.presets.find((x) => x.name === name)?.description || '';
  if (!keepSpec) setSpec(clone(state.presetSpec));
  else updateRequestPreview();
  applyExercise();
}

/** Build the form anew, so every input edits state.spec (a new object, or a new structure). */
function rebuild() {
  state.structure = structureKey(state.spec);
  renderForm($('#form'), state.spec, onFormChange);
  lockFields();
}

export function setSpec(spec) {
  state.spec = spec;
  rebuild();
  syncJson();
  validateSoon(0);
}

function onFormChange(structural) {
  if (structural || structureKey(state.spec) !== state.structure) rebuild();
  syncJson();
  validateSoon();
}

export function syncJson() {
  const ta = $('#json');
  schedulePreview();
  if (document.activeElement !== ta) ta.value = JSON.stringify(state.spec, null, 2);
  $('#json-error').textContent = '';
  updateRequestPreview();
}

export function onJsonInput() {
  let parsed;
  const msg = $('#json-error');
  try {
    parsed = JSON.parse($('#json').value);
  } catch (e) {
    msg.textContent = `Not valid JSON yet: ${e.message}`;
    return;
  }
  msg.textContent = isObj(parsed) ? '' : 'The spec must be a JSON object';
  if (msg.textContent) return;
  state.spec = parsed;
  rebuild();
  updateRequestPreview();
  validateSoon();
}

/** What Run sends: the preset plus a merge patch when that expresses the edit, else the full spec. */
export function requestBody() {
  // Another plant is no longer that preset: the job goes as a custom spec, named so.
  if (state.presetName && state.presetSpec && (!state.spec || state.spec.plant?.model === state.presetSpec.plant?.model)) {
    const patch = mergePatch(state.presetSpec, state.spec);
    if (!patch) return { preset: state.presetName };
    if (!patchHasNull(patch)) return { preset: state.presetName, overrides: patch };
  }
  return clone(state.spec);
}

function updateRequestPreview() {
  const body = requestBody();
  $('#request-preview').textContent = !body.preset ? 'Run sends the full spec above.'
    : `Run sends preset "${body.preset}" ${body.overrides ? `with overrides ${JSON.stringify(body.overrides)}` : 'unchanged'}`;
  $('#changed-count').textContent = body.overrides ? `${countLeaves(body.overrides)} changed` : body.preset ? 'preset values' : 'custom spec';
}

const countLeaves = (o) => (isObj(o) ? Object.values(o).reduce((a, v) => a + countLeaves(v), 0) : 1);

export async function runJob() {
  const btn = $('#run');
  btn.disabled = true;
  cancelValidation();
  try {
    const job = await api.submit(requestBody());
    state.submittedId = job.id;
    state.submittedJob = job;
    showProblems([], job.warnings || []);
    location.hash = jobHash(job.id);
    // In one column the plots are below the whole form: bring the run into view.
    if (matchMedia('(max-width: 1000px)').matches) $('#runbar').scrollIntoView({ block: 'start' });
  } catch (e) {
    if (e.status === 422) {
      showProblems(e.details, [], e.body?.error?.message);
      if (e.details.length) focusPath(e.details[0].path);
    } else if (e.status === 503) showGeneral('The server queue is full; try again in a few seconds.');
    else if (e.net) showGeneral('Could not start the run: the server is not answering. Press Run again once it is back.', true);
    else showGeneral(`Could not start the run: ${e.message}`);
  } finally {
    btn.disabled = false;
  }
}
