// The run history (GET /api/jobs, polled while some job has not ended), the selection of
// runs to overlay, and the run view's "Compare with" picker, which offers runs of the history.
// The overlay view itself is compare.js.
import { element, button, $, shortId } from './util.js';
import { api, isFinal, kindUnknown, isConv, isDesign } from './api.js';
import { renderHistory } from './tables.js';
import { state } from './state.js';
import { compareHash } from './routing.js';
import { noteOf } from './notes.js';
import { changesText, plantKey } from './lab.js';

let historyTimer = 0;

/** Who is signed in (GET /api/whoami), asked once: an instructor sees runs by student. */
let whoami;
const me = () => (whoami ||= api.whoami().catch(() => ({})));

export async function loadHistory() {
  try {
    state.me = await me();
    const res = await api.jobs(state.historyLimit, 0);
    state.history = res.jobs || [];
    state.total = res.total ?? state.history.length;
  } catch (e) {
    $('#history-body').replaceChildren(element('p', { class: 'muted' }, `Could not load the run history: ${e.message}`));
    return;
  }
  renderHistoryBox();
  // Sweeps, tuning and convergence runs look alike in a listing: ask for each such job once.
  const unknown = state.history.filter(kindUnknown);
  if (unknown.length) Promise.all(unknown.map((j) => api.job(j.id).catch(() => null))).then(renderHistoryBox);
  renderComparePicker(state.run);
  clearTimeout(historyTimer);
  if (state.history.some((j) => !isFinal(j.status))) historyTimer = setTimeout(loadHistory, 3000);
}

export function renderHistoryBox() {
  for (const id of [...state.selected]) if (!state.history.some((j) => j.id === id)) state.selected.delete(id);
  const onToggle = (id, on) => { if (on) state.selected.add(id); else state.selected.delete(id); updateCompareButton(); };
  const table = (jobs) => withDelete(renderHistory(jobs, state.selected, onToggle, state.run?.id));
  exportLinks();
  if (state.me?.role === 'instructor' && state.history.length) {
    // The instructor's view (SPEC 6.6): the workspace's runs, one table per student.
    const by = {};
    for (const j of state.history) (by[j.owner?.member || '—'] ||= []).push(j);
    $('#history-body').replaceChildren(element('div', { id: 'by-student' }, Object.keys(by).sort().map((m) => element('section', { class: 'student', dataset: { member: m } },
      element('h3', null, `${m} `, element('span', { class: 'muted small' }, `${by[m].length} run${by[m].length > 1 ? 's' : ''}`)), table(by[m])))));
  } else $('#history-body').replaceChildren(table(state.history));
  if (state.total > state.history.length) {
    $('#history-body').append(button('btn', { onclick: () => { state.historyLimit += 50; loadHistory(); } }, `Show more (${state.total - state.history.length} older)`));
  }
  $('#history-count').textContent = `${state.history.length}${state.total > state.history.length ? ` of ${state.total}` : ''}`;
  updateCompareButton();
}

/** A delete button on each row of a history table, with a confirmation. */
function withDelete(el) {
  el.querySelector('thead tr')?.append(element('th', null, ''));
  // A row kept from the last render (tables.js) has its button already.
  for (const tr of el.querySelectorAll('tbody tr[data-job]:not(:has(.del))')) {
    const id = tr.dataset.job;
    tr.append(element('td', null, button('btn small del', { title: 'Delete this run and its trajectory', 'aria-label': `delete ${id}`, onclick: () => deleteRun(id) }, 'Delete')));
  }
  return el;
}

async function deleteRun(id) {
  if (!confirm(`Delete run #${id.slice(0, 8)} and its trajectory? A run that has not ended is cancelled first. This cannot be undone.`)) return;
  try {
    await api.remove(id);
  } catch (e) {
    if (e.status !== 404) { alert(`Could not delete the run: ${e.message}`); return; }
  }
  state.selected.delete(id);
  if (state.run?.id === id) location.hash = '#/';
  loadHistory();
}

/** Links to the exports of the history: one CSV of summaries, a zip of every job. */
function exportLinks() {
  if ($('#export-csv')) return;
  $('#history .actions').prepend(
    element('a', { id: 'export-csv', class: 'btn', href: '/api/export/summaries.csv', download: 'backstep-summaries.csv', title: 'Every run\'s summary as one CSV' }, 'Export CSV'),
    element('a', { id: 'export-zip', class: 'btn', href: '/api/export/jobs.zip', download: 'backstep-jobs.zip', title: 'Every run\'s spec, summary and trajectory as a zip' }, 'Export zip'));
}

function updateCompareButton() {
  const btn = $('#compare-btn');
  btn.disabled = state.selected.size < 2;
  btn.textContent = `Overlay selected (${state.selected.size})`;
}

export const overlaySelected = () => { location.hash = compareHash([...state.selected]); };

/**
 * "Compare with" in the run view's actions: the finished single runs of the same plant
 * (same preset, plant unchanged) in the history. Drawn again as the history reloads.
 */
export function renderComparePicker(run) {
  const slot = $('#compare-slot');
  if (!slot) return;
  const peers = run && !run.ens && !run.conv && !run.design
    ? state.history.filter((j) => j.id !== run.id && j.status === 'completed' && !j.ensemble && !isConv(j) && !isDesign(j) && plantKey(j) === plantKey(run.job)).slice(0, 20) : [];
  if (!peers.length) { slot.replaceChildren(); return; }
  const pick = element('select', { id: 'compare-with', 'aria-label': 'Compare with', title: 'Overlay this run with another finished run of the same plant' },
    element('option', { value: '' }, 'Compare with…'),
    peers.map((j) => element('option', { value: j.id }, `#${shortId(j.id)} ${noteOf(j.id).name ? `“${noteOf(j.id).name}”` : changesText(j) || '(as given)'}`)));
  pick.onchange = () => { if (pick.value) location.hash = compareHash([pick.value, run.id]); };
  slot.replaceChildren(pick);
}
