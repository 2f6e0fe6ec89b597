// The run history (GET /api/jobs, polled while some job has not ended), the selection of
// runs to overlay, and the overlay view itself.
import { h, button, $, badge } from './util.js';
import { api, isFinal, kindUnknown } from './api.js';
import { color } from './plots.js';
import { renderCompareTable, renderHistory } from './tables.js';
import { S, board } from './state.js';
import { compareHash } from './routing.js';
import { closeStream } from './stream.js';
import { newRun, setTraj, progress, renderPicker, setRunHeader } from './run.js';

/** Who is signed in (GET /api/whoami), asked once: an instructor sees runs by student. */
let whoami;
const me = () => (whoami ||= api.whoami().catch(() => ({})));

export async function loadHistory() {
  try {
    S.me = await me();
    const res = await api.jobs(S.historyLimit || 50, 0);
    S.history = res.jobs || [];
    S.total = res.total ?? S.history.length;
  } catch (e) {
    $('#history-body').replaceChildren(h('p', { class: 'muted' }, `Could not load the run history: ${e.message}`));
    return;
  }
  renderHistoryBox();
  // Sweeps, tuning and convergence runs look alike in a listing: ask for each such job once.
  const unknown = S.history.filter(kindUnknown);
  if (unknown.length) Promise.all(unknown.map((j) => api.job(j.id).catch(() => null))).then(renderHistoryBox);
  if (S.run) setRunHeader(S.run);
  clearTimeout(S.historyTimer);
  if (S.history.some((j) => !isFinal(j.status))) S.historyTimer = setTimeout(loadHistory, 3000);
}

function renderHistoryBox() {
  for (const id of [...S.selected]) if (!S.history.some((j) => j.id === id)) S.selected.delete(id);
  const onToggle = (id, on) => { if (on) S.selected.add(id); else S.selected.delete(id); updateCompareButton(); };
  const table = (jobs) => withDelete(renderHistory(jobs, S.selected, onToggle, S.run?.id));
  exportLinks();
  if (S.me?.role === 'instructor' && S.history.length) {
    // The instructor's view (SPEC 6.6): the workspace's runs, one table per student.
    const by = {};
    for (const j of S.history) (by[j.owner?.member || '—'] ||= []).push(j);
    $('#history-body').replaceChildren(h('div', { id: 'by-student' }, Object.keys(by).sort().map((m) => h('section', { class: 'student', dataset: { member: m } },
      h('h3', null, `${m} `, h('span', { class: 'muted small' }, `${by[m].length} run${by[m].length > 1 ? 's' : ''}`)), table(by[m])))));
  } else $('#history-body').replaceChildren(table(S.history));
  if (S.total > S.history.length) {
    $('#history-body').append(button('btn', { onclick: () => { S.historyLimit = (S.historyLimit || 50) + 50; loadHistory(); } }, `Show more (${S.total - S.history.length} older)`));
  }
  $('#history-count').textContent = `${S.history.length}${S.total > S.history.length ? ` of ${S.total}` : ''}`;
  updateCompareButton();
}

/** A delete button on each row of a history table, with a confirmation. */
function withDelete(el) {
  el.querySelector('thead tr')?.append(h('th', null, ''));
  for (const tr of el.querySelectorAll('tbody tr[data-job]')) {
    const id = tr.dataset.job;
    tr.append(h('td', null, button('btn small del', { title: 'Delete this run and its trajectory', 'aria-label': `delete ${id}`, onclick: () => deleteRun(id) }, 'Delete')));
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
  S.selected.delete(id);
  if (S.run?.id === id) location.hash = '#/';
  loadHistory();
}

/** Links to the exports of the history: one CSV of summaries, a zip of every job. */
function exportLinks() {
  if ($('#export-csv')) return;
  $('#history .actions').prepend(
    h('a', { id: 'export-csv', class: 'btn', href: '/api/export/summaries.csv', download: 'backstep-summaries.csv', title: 'Every run\'s summary as one CSV' }, 'Export CSV'),
    h('a', { id: 'export-zip', class: 'btn', href: '/api/export/jobs.zip', download: 'backstep-jobs.zip', title: 'Every run\'s spec, summary and trajectory as a zip' }, 'Export zip'));
}

function updateCompareButton() {
  const btn = $('#compare-btn');
  btn.disabled = S.selected.size < 2;
  btn.textContent = `Overlay selected (${S.selected.size})`;
}

export const overlaySelected = () => { location.hash = compareHash([...S.selected]); };

export async function openCompare(ids) {
  closeStream();
  document.body.dataset.view = 'compare';
  S.run = null;
  renderPicker(null);
  $('#banner').hidden = true;
  $('#run-title').textContent = `Comparing ${ids.length} runs`;
  $('#run-actions').replaceChildren(h('a', { class: 'btn', href: compareHash(ids) }, 'Link to this comparison'));
  $('#status-line').textContent = 'Loading runs…';
  progress(0);
  let runs;
  try {
    runs = await Promise.all(ids.map(async (id) => {
      const [job, tr] = await Promise.all([api.job(id), api.trajectory(id)]);
      return setTraj({ ...newRun(job), final: true }, tr);
    }));
  } catch (e) {
    $('#status-line').textContent = `Could not load the runs: ${e.message}`;
    return;
  }
  S.compare = runs;
  const onePreset = new Set(runs.map((r) => r.job.preset)).size === 1;
  runs.forEach((r, i) => {
    r.color = color(i);
    if (onePreset) r.label = r.label.replace(/^\S+ /, ''); // the preset is in the title already
  });
  if (onePreset) $('#run-title').textContent = `Comparing ${ids.length} runs of ${runs[0].job.preset || 'a custom spec'}`;
  $('#status-line').replaceChildren(...runs.flatMap((r, i) => [h('span', { class: 'swatch', style: `background:${r.color}` }), ` ${r.label} `, badge(r.status), i < runs.length - 1 ? '  ·  ' : '']));
  progress(1, 'done');
  board.setRuns(runs);
  const box = $('#summary');
  box.hidden = false;
  box.replaceChildren(h('h2', null, 'Metrics side by side'), renderCompareTable(runs));
  for (const id of ids) S.selected.add(id);
  renderHistoryBox();
}
